#pragma once
// Root ignores permission bits (CAP_DAC_OVERRIDE), so a read-only folder does
// not stop its writes. These let the read-only-folder tests run as root too,
// as CI does: in this process by dropping the capability from the effective
// set for a scope, and for a child command by running it under setpriv with
// the capability out of its bounding set.

#include <linux/capability.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <string>

namespace dtx::test {

//! While alive, this process's permission checks apply to root as to its
//! owner (CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH off the effective set).
class WithoutDacOverride {
 public:
  WithoutDacOverride() {
    if (::geteuid() != 0) return;
    if (::syscall(SYS_capget, &header_, saved_) != 0) return;
    __user_cap_data_struct reduced[2] = {saved_[0], saved_[1]};
    reduced[0].effective &= ~((1u << CAP_DAC_OVERRIDE) | (1u << CAP_DAC_READ_SEARCH));
    dropped_ = ::syscall(SYS_capset, &header_, reduced) == 0;
  }
  ~WithoutDacOverride() {
    if (dropped_) ::syscall(SYS_capset, &header_, saved_);
  }
  WithoutDacOverride(const WithoutDacOverride&) = delete;
  WithoutDacOverride& operator=(const WithoutDacOverride&) = delete;
  //! False only for root when the capability could not be dropped.
  bool active() const { return ::geteuid() != 0 || dropped_; }

 private:
  __user_cap_header_struct header_{_LINUX_CAPABILITY_VERSION_3, 0};
  __user_cap_data_struct saved_[2]{};
  bool dropped_ = false;
};

//! `command` as run without the permission override: under setpriv for root.
inline std::string without_dac_override(const std::string& command) {
  if (::geteuid() != 0) return command;
  return "setpriv --bounding-set=-dac_override,-dac_read_search " + command;
}

}  // namespace dtx::test
