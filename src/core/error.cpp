#include "dtx/error.h"

namespace dtx {

const char* error_kind_name(ErrorKind kind) noexcept {
  switch (kind) {
    case ErrorKind::Usage: return "usage";
    case ErrorKind::Input: return "input";
    case ErrorKind::Unsupported: return "unsupported";
    case ErrorKind::Correspondence: return "correspondence";
    case ErrorKind::Solver: return "solver";
    case ErrorKind::Write: return "write";
    case ErrorKind::Interrupted: return "interrupted";
    case ErrorKind::Quality: return "quality";
    case ErrorKind::Resource: return "resource";
  }
  return "unknown";
}

}  // namespace dtx
