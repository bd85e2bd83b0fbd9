#include "core/error.h"

namespace tracemet {

void require(bool condition, const std::string& context, const std::string& what) {
  if (!condition) throw InputError(context + ": " + what);
}

}  // namespace tracemet
