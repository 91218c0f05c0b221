#include "protocol/version.h"

namespace lensroom::protocol {

std::string_view projectVersion() {
  return LENSROOM_VERSION;
}

}  // namespace lensroom::protocol
