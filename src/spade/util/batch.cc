#include "spade/util/batch.h"

#include <exception>

#include "spade/util/error_message.h"

namespace spade {

bool RunBatchItem(const std::string& item, const std::function<void()>& body,
                  const std::function<void(const std::string& message)>& report) {
  try {
    body();
    return true;
  } catch (const std::exception& e) {
    report(item + ": " + OneLineErrorMessage(e, item));
    return false;
  }
}

}  // namespace spade
