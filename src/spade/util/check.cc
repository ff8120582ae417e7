#include "spade/util/check.h"

namespace spade {

void ThrowError(const std::string& message) { throw Error(message); }

}  // namespace spade
