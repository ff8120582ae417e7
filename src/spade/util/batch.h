// One item of a batch (a frame of a list, a pair of a folder) run so that its failure does not end the run.
#pragma once

#include <functional>
#include <string>

namespace spade {

// Runs body(). Returns true when it returned. When it threw anything derived from std::exception — spade::Error,
// and also c10::Error (LibTorch), std::bad_alloc, cv::Exception, std::filesystem::filesystem_error — calls
// report("<item>: <OneLineErrorMessage>", no LibTorch backtrace) and returns false, so the caller counts the failure and goes on with the next item.
// Exceptions not derived from std::exception propagate.
bool RunBatchItem(const std::string& item, const std::function<void()>& body,
                  const std::function<void(const std::string& message)>& report);

}  // namespace spade
