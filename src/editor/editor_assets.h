#pragma once
// The editor's page and three.js, embedded in the library at build time
// (editor_assets.cpp), so an installed dtx serves them without the source tree.

#include <string_view>
#include <vector>

namespace dtx::detail {

struct EditorAsset {
  std::string_view path;  // URL path, e.g. "/editor.js"
  std::string_view mime;
  std::string_view bytes;
};

//! Every embedded file; "/" is the page.
const std::vector<EditorAsset>& editor_assets();

//! SHA-256 over the embedded files (the page's build id, sent as its ETag).
std::string_view editor_assets_hash();

}  // namespace dtx::detail
