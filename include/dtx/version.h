#pragma once
namespace dtx {
//! Semantic version of the dtx library and tool, e.g. "0.1.0".
const char* version() noexcept;
}  // namespace dtx
