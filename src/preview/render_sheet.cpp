#include "dtx/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

namespace dtx {

namespace {

// 3x5 bitmap font for labels: each glyph is 5 rows of 3 bits.
const std::array<std::uint8_t, 5>* glyph(char c) {
  static const std::array<std::uint8_t, 5> digits[10] = {
      {7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7}, {5, 5, 7, 1, 1},
      {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1}, {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7}};
  static const std::array<std::uint8_t, 5> letters[26] = {
      {2, 5, 7, 5, 5}, {6, 5, 6, 5, 6}, {3, 4, 4, 4, 3}, {6, 5, 5, 5, 6}, {7, 4, 6, 4, 7},
      {7, 4, 6, 4, 4}, {3, 4, 5, 5, 3}, {5, 5, 7, 5, 5}, {7, 2, 2, 2, 7}, {1, 1, 1, 5, 2},
      {5, 5, 6, 5, 5}, {4, 4, 4, 4, 7}, {5, 7, 7, 5, 5}, {6, 5, 5, 5, 5}, {2, 5, 5, 5, 2},
      {6, 5, 6, 4, 4}, {2, 5, 5, 6, 3}, {6, 5, 6, 5, 5}, {3, 4, 2, 1, 6}, {7, 2, 2, 2, 2},
      {5, 5, 5, 5, 7}, {5, 5, 5, 5, 2}, {5, 5, 7, 7, 5}, {5, 5, 2, 5, 5}, {5, 5, 2, 2, 2},
      {7, 1, 2, 4, 7}};
  static const std::array<std::uint8_t, 5> dash{0, 0, 7, 0, 0}, dot{0, 0, 0, 0, 2},
      colon{0, 2, 0, 2, 0}, space{0, 0, 0, 0, 0};
  if (c >= '0' && c <= '9') return &digits[c - '0'];
  if (c >= 'a' && c <= 'z') return &letters[c - 'a'];
  if (c >= 'A' && c <= 'Z') return &letters[c - 'A'];
  if (c == '-' || c == '_') return &dash;
  if (c == '.') return &dot;
  if (c == ':') return &colon;
  return &space;
}

void draw_label(Image& img, int x0, int y0, const std::string& text, int scale) {
  int x = x0;
  for (char c : text) {
    const auto* g = glyph(c);
    for (int r = 0; r < 5; ++r)
      for (int b = 0; b < 3; ++b)
        if ((*g)[r] & (4 >> b))
          for (int dy = 0; dy < scale; ++dy)
            for (int dx = 0; dx < scale; ++dx) {
              const int px = x + b * scale + dx, py = y0 + r * scale + dy;
              if (px < 0 || py < 0 || px >= img.width || py >= img.height) continue;
              std::uint8_t* p = &img.rgb[3 * (static_cast<std::size_t>(py) * img.width + px)];
              p[0] = 20, p[1] = 20, p[2] = 20;
            }
    x += 4 * scale;
  }
}

struct Camera {
  Eigen::Matrix3d R;  // world -> view (rows: right, up, towards viewer)
  Eigen::Vector3d center;
  double scale = 1;   // pixels per world unit
};

// Azimuth (degrees) of the horizontal axis along which the meshes are thinnest.
double thin_axis_azimuth(const std::vector<const TriMesh*>& meshes) {
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const TriMesh* m : meshes)
    if (m->V.rows()) lo = lo.cwiseMin(m->V.colwise().minCoeff()), hi = hi.cwiseMax(m->V.colwise().maxCoeff());
  if (!lo.allFinite()) return 0;
  return (hi.x() - lo.x()) < (hi.z() - lo.z()) ? 90.0 : 0.0;  // look along x (from +x) or along z
}

Camera fit_camera(const std::vector<const TriMesh*>& meshes, const SheetOptions& o, double base_azimuth) {
  const double az = (base_azimuth + o.azimuth_deg) * M_PI / 180, el = o.elevation_deg * M_PI / 180;
  const Eigen::Vector3d towards_viewer(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el));
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(towards_viewer).normalized();
  const Eigen::Vector3d up = towards_viewer.cross(right);
  Camera cam;
  cam.R.row(0) = right;
  cam.R.row(1) = up;
  cam.R.row(2) = towards_viewer;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const TriMesh* m : meshes)
    for (Eigen::Index v = 0; v < m->V.rows(); ++v) {
      const Eigen::Vector3d p = cam.R * m->V.row(v).transpose();
      lo = lo.cwiseMin(p.head<2>());
      hi = hi.cwiseMax(p.head<2>());
    }
  if (!std::isfinite(lo.x())) lo.setZero(), hi.setOnes();
  const Eigen::Vector2d mid = 0.5 * (lo + hi), ext = (hi - lo).cwiseMax(1e-12);
  cam.center = cam.R.transpose() * Eigen::Vector3d(mid.x(), mid.y(), 0);
  cam.scale = 0.9 * std::min(o.cell_width / ext.x(), o.cell_height / ext.y());
  return cam;
}

// Rasterizes one mesh into a panel of `img` at (x0, y0) with a z-buffer.
void draw_mesh(Image& img, std::vector<float>& depth, int x0, int y0, int w, int h, const TriMesh& m,
               const Camera& cam) {
  const Eigen::Vector3d key = Eigen::Vector3d(0.4, 0.7, 0.6).normalized();
  const Eigen::Vector3d fill = Eigen::Vector3d(-0.6, 0.2, 0.5).normalized();
  const Eigen::Vector3d base(0.78, 0.72, 0.62);
  Eigen::MatrixX3d P(m.V.rows(), 3);
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
    const Eigen::Vector3d q = cam.R * (m.V.row(v).transpose() - cam.center);
    P.row(v) << x0 + 0.5 * w + q.x() * cam.scale, y0 + 0.5 * h - q.y() * cam.scale, q.z();
  }
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = P.row(m.F(f, 0)), b = P.row(m.F(f, 1)), c = P.row(m.F(f, 2));
    if (!a.allFinite() || !b.allFinite() || !c.allFinite()) continue;
    const Eigen::Vector3d wa = m.V.row(m.F(f, 0)), wb = m.V.row(m.F(f, 1)), wc = m.V.row(m.F(f, 2));
    Eigen::Vector3d n = cam.R * (wb - wa).cross(wc - wa);
    if (n.norm() == 0) continue;
    n.normalize();
    if (n.z() < 0) n = -n;  // two-sided
    const double shade = 0.15 + 0.7 * std::max(0.0, n.dot(key)) + 0.25 * std::max(0.0, n.dot(fill));
    const Eigen::Vector3d col = (base * shade).cwiseMin(1.0) * 255.0;
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::abs(area) < 1e-12) continue;
    const int minx = std::max(x0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int maxx = std::min(x0 + w - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int miny = std::max(y0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int maxy = std::min(y0 + h - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    for (int y = miny; y <= maxy; ++y)
      for (int x = minx; x <= maxx; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double w0 = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) / area;
        const double w1 = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) / area;
        const double w2 = 1 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const float z = static_cast<float>(w0 * a.z() + w1 * b.z() + w2 * c.z());
        const std::size_t i = static_cast<std::size_t>(y) * img.width + x;
        if (z <= depth[i]) continue;
        depth[i] = z;
        for (int k = 0; k < 3; ++k) img.rgb[3 * i + k] = static_cast<std::uint8_t>(col[k]);
      }
  }
}

}  // namespace

Image render_sheet(const std::vector<SheetCell>& cells, const SheetOptions& o) {
  std::size_t panels = 0;
  for (const SheetCell& c : cells) panels = std::max(panels, c.meshes.size());
  panels = std::max<std::size_t>(panels, 1);
  std::vector<Camera> cams;
  double base_azimuth = 0;
  for (std::size_t k = 0; k < panels; ++k) {
    std::vector<const TriMesh*> all;
    for (const SheetCell& c : cells)
      if (k < c.meshes.size()) all.push_back(c.meshes[k]);
    if (k == 0 && o.auto_view) base_azimuth = thin_axis_azimuth(all);
    cams.push_back(fit_camera(all, o, base_azimuth));
  }
  const int n = static_cast<int>(std::max<std::size_t>(cells.size(), 1));
  const int cols = o.columns > 0 ? o.columns
                                 : std::max(1, static_cast<int>(std::ceil(std::sqrt(n / static_cast<double>(panels)))));
  const int rows = (n + cols - 1) / cols;
  const int cell_w = o.cell_width * static_cast<int>(panels);
  Image img;
  img.width = cols * cell_w;
  img.height = rows * o.cell_height;
  img.rgb.assign(static_cast<std::size_t>(img.width) * img.height * 3, 0);
  std::vector<float> depth(static_cast<std::size_t>(img.width) * img.height, -std::numeric_limits<float>::infinity());
  for (int y = 0; y < img.height; ++y)  // soft vertical gradient background
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t g = static_cast<std::uint8_t>(235 - 40.0 * y / img.height);
      std::uint8_t* p = &img.rgb[3 * (static_cast<std::size_t>(y) * img.width + x)];
      p[0] = g, p[1] = g, p[2] = static_cast<std::uint8_t>(std::min(255, g + 10));
    }
  for (int i = 0; i < static_cast<int>(cells.size()); ++i) {
    const int cx = (i % cols) * cell_w, cy = (i / cols) * o.cell_height;
    for (std::size_t k = 0; k < cells[i].meshes.size(); ++k)
      draw_mesh(img, depth, cx + static_cast<int>(k) * o.cell_width, cy, o.cell_width, o.cell_height,
                *cells[i].meshes[k], cams[k]);
    draw_label(img, cx + 6, cy + 6, cells[i].label, std::max(1, o.cell_height / 120));
  }
  // cell separators
  for (int x = 0; x < img.width; ++x)
    for (int r = 1; r < rows; ++r) std::fill_n(&img.rgb[3 * (static_cast<std::size_t>(r * o.cell_height) * img.width + x)], 3, 160);
  for (int y = 0; y < img.height; ++y)
    for (int c = 1; c < cols; ++c) std::fill_n(&img.rgb[3 * (static_cast<std::size_t>(y) * img.width + c * cell_w)], 3, 160);
  return img;
}

}  // namespace dtx
