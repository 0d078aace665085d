// The files of src/editor/web/ assembled into the object with `.incbin`
// (GNU as): no generated source, no megabyte string literals for the
// compiler, and CMake reruns this file when a web file changes
// (OBJECT_DEPENDS in CMakeLists.txt). DTX_EDITOR_WEB_DIR is that folder;
// editor_web_hash.h (generated) carries the files' hash, so that ccache,
// which cannot see .incbin's files, misses when they change.

#include "editor_assets.h"
#include "editor_web_hash.h"

#ifndef DTX_EDITOR_WEB_DIR
#error "DTX_EDITOR_WEB_DIR must name src/editor/web (CMakeLists.txt)"
#endif

// Each file becomes NAME .. NAME_end in .rodata; a trailing NUL keeps the
// symbol after the data distinct even for an empty file.
#define DTX_INCBIN(name, file)                                                     \
  __asm__(".section .rodata\n"                                                     \
          ".balign 16\n"                                                           \
          ".type " #name ", @object\n" #name ":\n"                                 \
          ".incbin \"" DTX_EDITOR_WEB_DIR "/" file "\"\n" #name "_end:\n"          \
          ".byte 0\n"                                                              \
          ".previous\n");                                                          \
  extern "C" const char name[];                                                    \
  extern "C" const char name##_end[];

DTX_INCBIN(dtx_editor_index_html, "index.html")
DTX_INCBIN(dtx_editor_editor_js, "editor.js")
DTX_INCBIN(dtx_editor_editor_css, "editor.css")
DTX_INCBIN(dtx_editor_three_module_js, "vendor/three/three.module.js")
DTX_INCBIN(dtx_editor_three_core_js, "vendor/three/three.core.js")
DTX_INCBIN(dtx_editor_orbit_controls_js, "vendor/three/OrbitControls.js")
DTX_INCBIN(dtx_editor_three_license, "vendor/three/LICENSE")

namespace dtx::detail {

namespace {
std::string_view span(const char* begin, const char* end) {
  return {begin, static_cast<std::size_t>(end - begin)};
}
}  // namespace

std::string_view editor_assets_hash() { return DTX_EDITOR_WEB_HASH; }

const std::vector<EditorAsset>& editor_assets() {
  // Scripts as "application/javascript; charset=utf-8", a type httplib does
  // not compress: its Brotli (quality 11) took 4 s for three.core.js on every
  // page load, where 127.0.0.1 needs no compression (test "editor: the page ...").
  constexpr std::string_view js = "application/javascript; charset=utf-8";
  static const std::vector<EditorAsset> assets = {
      {"/", "text/html; charset=utf-8", span(dtx_editor_index_html, dtx_editor_index_html_end)},
      {"/editor.js", js, span(dtx_editor_editor_js, dtx_editor_editor_js_end)},
      {"/editor.css", "text/css; charset=utf-8", span(dtx_editor_editor_css, dtx_editor_editor_css_end)},
      {"/three.module.js", js,
       span(dtx_editor_three_module_js, dtx_editor_three_module_js_end)},
      {"/three.core.js", js, span(dtx_editor_three_core_js, dtx_editor_three_core_js_end)},
      {"/OrbitControls.js", js,
       span(dtx_editor_orbit_controls_js, dtx_editor_orbit_controls_js_end)},
      {"/three-LICENSE.txt", "text/plain; charset=utf-8", span(dtx_editor_three_license, dtx_editor_three_license_end)},
  };
  return assets;
}

}  // namespace dtx::detail
