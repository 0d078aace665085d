#include "channel.h"

#include <algorithm>
#include <cmath>

namespace dtx {

int channel_width(AnimPath path) {
  switch (path) {
    case AnimPath::Translation:
    case AnimPath::Scale: return 3;
    case AnimPath::Rotation: return 4;
    case AnimPath::Weights: return 0;
  }
  return 0;
}

std::string channel_problem(const Channel& c) {
  if (c.input.empty()) return "has no keys";
  for (std::size_t k = 0; k < c.input.size(); ++k) {
    if (!std::isfinite(c.input[k])) return "key time " + std::to_string(k) + " is not finite";
    if (k > 0 && !(c.input[k] > c.input[k - 1])) return "key times are not strictly increasing";
  }
  const Eigen::Index per_key = c.interpolation == Interpolation::CubicSpline ? 3 : 1;
  if (c.output.rows() != static_cast<Eigen::Index>(c.input.size()) * per_key)
    return std::to_string(c.output.rows()) + " output rows for " + std::to_string(c.input.size()) + " keys";
  const int width = channel_width(c.path);
  if (width > 0 ? c.output.cols() != width : c.output.cols() == 0)
    return std::to_string(c.output.cols()) + " output columns";
  if (!c.output.allFinite()) return "output values are not finite";
  return {};
}

Eigen::Quaterniond slerp_shortest(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b_in, double s) {
  Eigen::Quaterniond b = b_in;
  double d = a.dot(b);
  if (d < 0) {
    b.coeffs() = -b.coeffs();
    d = -d;
  }
  double wa, wb;
  if (d > 1 - 1e-12) {  // nearly equal: sin(theta) ~ 0, lerp is exact to rounding
    wa = 1 - s;
    wb = s;
  } else {
    const double theta = std::acos(std::min(d, 1.0));
    const double st = std::sin(theta);
    wa = std::sin((1 - s) * theta) / st;
    wb = std::sin(s * theta) / st;
  }
  Eigen::Quaterniond q;
  q.coeffs() = wa * a.coeffs() + wb * b.coeffs();
  return q.normalized();
}

Eigen::VectorXd evaluate_channel(const Channel& c, double t) {
  const auto& in = c.input;
  const bool cubic = c.interpolation == Interpolation::CubicSpline;
  auto value = [&](std::size_t k) -> Eigen::VectorXd {
    return c.output.row(cubic ? 3 * k + 1 : k).transpose();
  };
  const bool rotation = c.path == AnimPath::Rotation;
  auto finish = [&](Eigen::VectorXd v) {
    if (rotation) {
      const double n = v.norm();
      if (n > 0)
        v /= n;
      else
        v = Eigen::Vector4d(0, 0, 0, 1);  // zero quaternion in the data: no rotation rather than a collapse
    }
    return v;
  };
  if (t <= in.front()) return finish(value(0));
  if (t >= in.back()) return finish(value(in.size() - 1));
  // Key interval [k, k+1] holding t.
  const std::size_t k = static_cast<std::size_t>(std::upper_bound(in.begin(), in.end(), t) - in.begin()) - 1;
  const double td = in[k + 1] - in[k];
  const double s = (t - in[k]) / td;
  switch (c.interpolation) {
    case Interpolation::Step: return finish(value(k));
    case Interpolation::Linear: {
      if (rotation) {
        const Eigen::VectorXd a = value(k), b = value(k + 1);
        const Eigen::Quaterniond qa(a[3], a[0], a[1], a[2]), qb(b[3], b[0], b[1], b[2]);
        const Eigen::Quaterniond q = slerp_shortest(qa.normalized(), qb.normalized(), s);
        return Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
      }
      return (1 - s) * value(k) + s * value(k + 1);
    }
    case Interpolation::CubicSpline: {
      // glTF 2.0 Appendix C: Hermite spline with tangents scaled by the key interval.
      const double s2 = s * s, s3 = s2 * s;
      const Eigen::VectorXd v0 = c.output.row(3 * k + 1).transpose();
      const Eigen::VectorXd b0 = c.output.row(3 * k + 2).transpose();        // out-tangent of k
      const Eigen::VectorXd a1 = c.output.row(3 * (k + 1)).transpose();      // in-tangent of k+1
      const Eigen::VectorXd v1 = c.output.row(3 * (k + 1) + 1).transpose();
      return finish((2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * td * b0 + (-2 * s3 + 3 * s2) * v1 +
                    (s3 - s2) * td * a1);
    }
  }
  return finish(value(k));
}

}  // namespace dtx
