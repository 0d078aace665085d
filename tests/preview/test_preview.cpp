#include <catch2/catch.hpp>

#include <filesystem>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/preview.h"

namespace {

dtx::TriMesh cube(double size, const Eigen::RowVector3d& offset) {
  dtx::TriMesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.V.row(i) = Eigen::RowVector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1) * size + offset;
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

// Pixels that differ from the background gradient (which is grey: r == g).
int shaded_pixels(const dtx::Image& img, int x0, int x1) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = x0; x < x1; ++x) {
      const auto* p = &img.rgb[3 * (static_cast<std::size_t>(y) * img.width + x)];
      if (p[0] != p[1]) ++n;
    }
  return n;
}

}  // namespace

TEST_CASE("contact sheet lays out cells and panels and draws the meshes") {
  const dtx::TriMesh a = cube(1, {0, 0, 0}), b = cube(1, {3, 0, 0});
  dtx::SheetOptions o;
  o.cell_width = 64;
  o.cell_height = 48;
  std::vector<dtx::SheetCell> cells = {{{&a, &b}, "0"}, {{&b, &a}, "1"}, {{&a, &a}, "2"}};
  const dtx::Image img = dtx::render_sheet(cells, o);
  // 3 cells of 2 panels: about square -> 2 columns, 2 rows
  CHECK(img.width == 2 * 2 * 64);
  CHECK(img.height == 2 * 48);
  // each panel of the first cell shows its mesh, sharing a camera with its column:
  // in cell 0 panel 0 holds `a`, which is on the left of the union of a and b
  CHECK(shaded_pixels(img, 0, 64) > 200);
  CHECK(shaded_pixels(img, 64, 128) > 200);
  // the empty fourth cell stays background
  int empty = 0;
  for (int y = 48; y < 96; ++y)
    for (int x = 129; x < 256; ++x) empty += img.rgb[3 * (y * img.width + x)] != img.rgb[3 * (y * img.width + x) + 1];
  CHECK(empty == 0);
}

TEST_CASE("a moving mesh lands in different pixels under the shared camera") {
  const dtx::TriMesh a = cube(1, {0, 0, 0}), b = cube(1, {0, 5, 0});
  dtx::SheetOptions o;
  o.cell_width = o.cell_height = 64;
  o.columns = 2;
  const dtx::Image img = dtx::render_sheet({{{&a}, ""}, {{&b}, ""}}, o);
  auto top_rows = [&](int x0) {
    int n = 0;
    for (int y = 0; y < 32; ++y)
      for (int x = x0; x < x0 + 64; ++x) n += img.rgb[3 * (y * img.width + x)] != img.rgb[3 * (y * img.width + x) + 1];
    return n;
  };
  CHECK(top_rows(0) == 0);   // the low cube stays in the lower half
  CHECK(top_rows(64) > 50);  // the raised one is drawn near the top
}

TEST_CASE("PNG output is a valid PNG, written atomically") {
  const auto dir = std::filesystem::temp_directory_path() / "dtx_preview_test";
  std::filesystem::create_directories(dir);
  const dtx::TriMesh a = cube(1, {0, 0, 0});
  const dtx::Image img = dtx::render_sheet({{{&a}, "12 0.5s"}});
  const std::string path = (dir / "sheet.png").string();
  dtx::write_png(path, img);
  const std::string bytes = dtx::read_file(path);
  REQUIRE(bytes.size() > 100);
  CHECK(bytes.substr(1, 3) == "PNG");
  CHECK_THROWS_AS(dtx::write_png((dir / "x.png").string(), dtx::Image{}), dtx::WriteError);
  CHECK_THROWS_AS(dtx::write_png((dir / "missing/x.png").string(), img), dtx::WriteError);
  std::filesystem::remove_all(dir);
}
