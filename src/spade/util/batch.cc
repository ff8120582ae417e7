#include "spade/util/batch.h"

#include <exception>

namespace spade {

bool RunBatchItem(const std::string& item, const std::function<void()>& body,
                  const std::function<void(const std::string& message)>& report) {
  try {
    body();
    return true;
  } catch (const std::exception& e) {
    const char* what = e.what();
    report(item + ": " + (what != nullptr && *what ? what : "unknown error"));
    return false;
  }
}

}  // namespace spade
