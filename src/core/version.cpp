#include "dtx/version.h"

namespace dtx {
const char* version() noexcept { return DTX_VERSION_STRING; }
}  // namespace dtx
