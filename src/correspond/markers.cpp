#include "json_unique.h"
#include "dtx/markers.h"
#include "dtx/mesh.h"
#include "markers_internal.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include <Eigen/SVD>
#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/hash.h"

namespace dtx {

namespace {

// A marker of two 0-based vertex indices (.cons and YAML lists).
MarkerSpec index_marker(const std::string& where, long long source, long long target) {
  for (long long x : {source, target})
    if (x < 0 || x > std::numeric_limits<int>::max())
      throw InputError(where + ": vertex index " + std::to_string(x) + " is not a valid index");
  MarkerSpec m;
  m.source.vertex = static_cast<int>(source);
  m.target.vertex = static_cast<int>(target);
  return m;
}

std::string label(const MarkerSpec& m, std::size_t i) {
  std::string s = "marker " + std::to_string(i);
  if (!m.name.empty()) s += " ('" + m.name + "')";
  return s;
}

MarkerPoint parse_point(const nlohmann::json& j, const std::string& where) {
  MarkerPoint p;
  if (j.is_number_integer() || j.is_number_unsigned()) {
    const long long v = j.get<long long>();
    if (v < 0 || v > std::numeric_limits<int>::max())
      throw InputError(where + ": vertex index " + std::to_string(v) + " is not a valid index");
    p.vertex = static_cast<int>(v);
    return p;
  }
  if (j.is_array()) {
    if (j.size() != 3) throw InputError(where + ": a position needs 3 numbers, got " + std::to_string(j.size()));
    for (int d = 0; d < 3; ++d) {
      if (!j[d].is_number()) throw InputError(where + ": position coordinate " + std::to_string(d) + " is not a number");
      p.position[d] = j[d].get<double>();
      if (!std::isfinite(p.position[d])) throw InputError(where + ": position coordinate is not finite");
    }
    return p;
  }
  throw InputError(where + ": expected a vertex index (integer >= 0) or a position [x, y, z], got " +
                   std::string(j.type_name()));
}

MarkerFile parse_json(std::string_view text, const std::string& name) {
  nlohmann::json doc;
  try {
    doc = detail::parse_json_unique(text, name);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(name + ": malformed JSON: " + e.what());
  }
  if (!doc.is_object()) throw InputError(name + ": the top level must be an object with a \"markers\" array");
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    const std::string& k = it.key();
    if (k != "$schema" && k != "format" && k != "version" && k != "markers" && k != "description")
      throw InputError(name + ": unknown key \"" + k + "\" at the top level");
  }
  if (doc.contains("format") && doc["format"] != "dtx-markers")
    throw InputError(name + ": \"format\" must be \"dtx-markers\"");
  if (doc.contains("version") && doc["version"] != 1)
    throw InputError(name + ": unsupported markers version " + doc["version"].dump() + " (this dtx reads 1)");
  if (!doc.contains("markers") || !doc["markers"].is_array())
    throw InputError(name + ": missing \"markers\" array");
  MarkerFile out;
  out.path = name;
  const auto& list = doc["markers"];
  for (std::size_t i = 0; i < list.size(); ++i) {
    const auto& m = list[i];
    const std::string where = name + ": markers[" + std::to_string(i) + "]";
    if (!m.is_object()) throw InputError(where + ": expected an object with \"source\" and \"target\"");
    for (auto it = m.begin(); it != m.end(); ++it)
      if (it.key() != "name" && it.key() != "source" && it.key() != "target")
        throw InputError(where + ": unknown key \"" + it.key() + "\"");
    if (!m.contains("source")) throw InputError(where + ": missing \"source\"");
    if (!m.contains("target")) throw InputError(where + ": missing \"target\"");
    MarkerSpec s;
    if (m.contains("name")) {
      if (!m["name"].is_string()) throw InputError(where + ": \"name\" must be a string");
      s.name = m["name"].get<std::string>();
    }
    s.source = parse_point(m["source"], where + ".source");
    s.target = parse_point(m["target"], where + ".target");
    out.markers.push_back(std::move(s));
  }
  return out;
}

// Calls f(line_number, line) for each line of text, numbered from 1, without
// its newline (a last line without one too).
template <class F>
void for_each_line(std::string_view text, F&& f) {
  int line_no = 0;
  for (std::size_t pos = 0; pos < text.size();) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    f(++line_no, text.substr(pos, end - pos));
    pos = end + 1;
  }
}

// .cons: "N" then N lines "SRC, TGT" (comma and/or blanks between).
MarkerFile parse_cons(std::string_view text, const std::string& name) {
  MarkerFile out;
  out.path = name;
  long long expected = -1;
  for_each_line(text, [&](int line_no, std::string_view line) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.remove_suffix(1);
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    if (line.empty() || line.front() == '#') return;
    const std::string where = name + ":" + std::to_string(line_no);
    std::vector<long long> nums;
    const char* p = line.data();
    const char* e = line.data() + line.size();
    while (p < e) {
      while (p < e && (*p == ' ' || *p == '\t' || *p == ',')) ++p;
      if (p >= e) break;
      long long v = 0;
      auto [q, ec] = std::from_chars(p, e, v);
      if (ec != std::errc() || (q < e && *q != ' ' && *q != '\t' && *q != ','))
        throw InputError(where + ": expected integers, got \"" + std::string(line) + "\"");
      nums.push_back(v);
      p = q;
    }
    if (expected < 0) {
      if (nums.size() != 1 || nums[0] < 0)
        throw InputError(where + ": the first line must be the marker count, got \"" + std::string(line) + "\"");
      expected = nums[0];
      return;
    }
    if (nums.size() != 2) throw InputError(where + ": expected \"SRC, TGT\", got \"" + std::string(line) + "\"");
    out.markers.push_back(index_marker(where, nums[0], nums[1]));
  });
  if (expected < 0) throw InputError(name + ": empty markers file");
  if (static_cast<long long>(out.markers.size()) != expected)
    throw InputError(name + ": the first line announces " + std::to_string(expected) + " markers, the file has " +
                     std::to_string(out.markers.size()));
  return out;
}

// The YAML marker lists of public implementations: a `markers:` block list of
// quoted "SRC:TGT" strings (0-based). Parsed by hand, strictly: comments,
// blank lines, an optional leading `---`, the one key `markers:` and its
// `- "SRC:TGT"` items; anything else of YAML is refused.
MarkerFile parse_yaml(std::string_view text, const std::string& name) {
  MarkerFile out;
  out.path = name;
  bool seen_key = false, seen_doc = false;
  std::size_t indent = std::string_view::npos;  // of the items
  for_each_line(text, [&](int line_no, std::string_view line) {
    const std::string where = name + ":" + std::to_string(line_no);
    if (line_no == 1 && line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.find('\t') != std::string_view::npos)
      throw InputError(where + ": tab character (YAML indents with spaces only)");
    // Strip a comment: '#' at the start or after a blank, outside quotes.
    char quote = 0;
    for (std::size_t k = 0; k < line.size(); ++k) {
      const char c = line[k];
      if (quote) {
        if (c == quote) quote = 0;
      } else if (c == '"' || c == '\'') {
        quote = c;
      } else if (c == '#' && (k == 0 || line[k - 1] == ' ')) {
        line = line.substr(0, k);
        break;
      }
    }
    while (!line.empty() && line.back() == ' ') line.remove_suffix(1);
    if (line.empty()) return;
    std::size_t lead = 0;
    while (lead < line.size() && line[lead] == ' ') ++lead;
    const std::string_view body = line.substr(lead);
    if (!seen_key) {
      if (lead == 0 && body == "---" && !seen_doc) {
        seen_doc = true;
        return;
      }
      if (lead != 0 || body != "markers:")
        throw InputError(where + ": expected \"markers:\" (a YAML marker list is a \"markers:\" key followed by "
                                 "'- \"SRC:TGT\"' items), got \"" + std::string(line) + "\"");
      seen_key = true;
      return;
    }
    if (body.size() < 2 || body[0] != '-' || body[1] != ' ')
      throw InputError(where + ": expected a list item '- \"SRC:TGT\"' under \"markers:\", got \"" +
                       std::string(line) + "\" (only the \"markers\" key is read)");
    if (indent == std::string_view::npos) indent = lead;
    if (lead != indent)
      throw InputError(where + ": list item indented by " + std::to_string(lead) + " spaces, the first by " +
                       std::to_string(indent));
    std::string_view item = body.substr(2);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    if (item.size() < 2 || !((item.front() == '"' && item.back() == '"') || (item.front() == '\'' && item.back() == '\'')))
      throw InputError(where + ": expected a quoted \"SRC:TGT\" string, got " + std::string(item) +
                       (item.find(':') != std::string_view::npos
                            ? " (unquoted, YAML 1.1 reads digits:digits as a base-60 number: quote it)"
                            : ""));
    item = item.substr(1, item.size() - 2);
    const std::size_t colon = item.find(':');
    long long v[2] = {-1, -1};
    bool ok = colon != std::string_view::npos;
    for (int k = 0; ok && k < 2; ++k) {
      const std::string_view part = k == 0 ? item.substr(0, colon) : item.substr(colon + 1);
      const char* b = part.data();
      const char* e = b + part.size();
      auto [q, ec] = std::from_chars(b, e, v[k]);
      ok = !part.empty() && ec == std::errc() && q == e;
    }
    if (!ok) throw InputError(where + ": expected \"SRC:TGT\" with two 0-based vertex indices, got \"" + std::string(item) + "\"");
    out.markers.push_back(index_marker(where, v[0], v[1]));
  });
  if (!seen_key) throw InputError(name + ": no \"markers:\" list");
  return out;
}

bool yaml_name(const std::string& name) {
  auto ends = [&](const char* suf) {
    const std::size_t n = std::char_traits<char>::length(suf);
    if (name.size() < n) return false;
    for (std::size_t k = 0; k < n; ++k)
      if (std::tolower(static_cast<unsigned char>(name[name.size() - n + k])) != suf[k]) return false;
    return true;
  };
  return ends(".yaml") || ends(".yml");
}

// First line that is neither blank nor a comment starts with "markers:" (or is "---").
bool looks_like_yaml(std::string_view text) {
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.front()))) line.remove_prefix(1);
    if (line.empty() || line.front() == '#') continue;
    return line.substr(0, 8) == "markers:" || line.substr(0, 3) == "---";
  }
  return false;
}

int resolve_point(const MarkerPoint& p, const WeldedMesh& mesh, const std::string& where, const char* side) {
  if (p.vertex >= 0) {
    const std::size_t n = mesh.to_welded.empty() ? static_cast<std::size_t>(mesh.mesh.V.rows()) : mesh.to_welded.size();
    if (static_cast<std::size_t>(p.vertex) >= n)
      throw CorrespondenceError(where + ": " + side + " vertex " + std::to_string(p.vertex) + " is out of range (the " +
                                side + " mesh has " + std::to_string(n) + " vertices)");
    return mesh.to_welded.empty() ? p.vertex : mesh.to_welded[p.vertex];
  }
  const auto& V = mesh.mesh.V;
  if (V.rows() == 0) throw CorrespondenceError(where + ": the " + std::string(side) + " mesh has no vertices");
  Eigen::Index best = 0;
  (V.rowwise() - p.position.transpose()).rowwise().squaredNorm().minCoeff(&best);
  return static_cast<int>(best);
}

// True when the points span less than a line: second singular value of the
// centered points tiny relative to the first.
bool collinear(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::MatrixX3d X(pts.size(), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) X.row(i) = (pts[i] - mean).transpose();
  const Eigen::Vector3d s = Eigen::JacobiSVD<Eigen::MatrixX3d>(X).singularValues();
  return !(s[0] > 0) || s[1] <= 1e-6 * s[0];
}

}  // namespace

MarkerFile parse_markers(std::string_view text, const std::string& name) {
  std::size_t i = 0;
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") i = 3;  // UTF-8 BOM
  while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  if (i < text.size() && (text[i] == '{' || text[i] == '[')) return parse_json(text, name);
  if (yaml_name(name) || looks_like_yaml(text.substr(i))) return parse_yaml(text, name);
  return parse_cons(text, name);
}

MarkerFile read_markers(const std::string& path) { return parse_markers(read_file(path), path); }

std::vector<Marker> resolve_markers(const MarkerFile& file, const WeldedMesh& source, const WeldedMesh& target) {
  const std::string& name = file.path.empty() ? std::string("markers") : file.path;
  std::vector<Marker> out;
  std::map<int, std::pair<int, std::size_t>> by_source;  // welded source -> (target, marker index)
  for (std::size_t i = 0; i < file.markers.size(); ++i) {
    const MarkerSpec& m = file.markers[i];
    const std::string where = name + ": " + label(m, i);
    const Marker r{resolve_point(m.source, source, where, "source"), resolve_point(m.target, target, where, "target")};
    auto [it, inserted] = by_source.emplace(r.source, std::make_pair(r.target, i));
    if (!inserted) {
      if (it->second.first != r.target)
        throw CorrespondenceError(where + ": source vertex " + std::to_string(r.source) +
                                  " (welded) is already paired with target vertex " + std::to_string(it->second.first) +
                                  " by " + label(file.markers[it->second.second], it->second.second) +
                                  "; this marker pairs it with " + std::to_string(r.target));
      continue;  // exact duplicate
    }
    out.push_back(r);
  }
  if (out.size() < 3)
    throw CorrespondenceError(name + ": " + std::to_string(out.size()) +
                              " distinct markers; the similarity pre-alignment needs at least 3 non-collinear ones");
  std::vector<Eigen::Vector3d> ps, pt;
  for (const Marker& m : out) {
    ps.push_back(source.mesh.V.row(m.source).transpose());
    pt.push_back(target.mesh.V.row(m.target).transpose());
  }
  if (collinear(ps))
    throw CorrespondenceError(name + ": the markers' source vertices are collinear; the similarity pre-alignment "
                              "needs at least 3 non-collinear markers");
  if (collinear(pt))
    throw CorrespondenceError(name + ": the markers' target vertices are collinear; the similarity pre-alignment "
                              "needs at least 3 non-collinear markers");
  return out;
}

MarkerFile markers_to_indices(const MarkerFile& file, const WeldedMesh& source, const WeldedMesh& target,
                              double* snapped) {
  const std::vector<Marker> welded = marker_vertices(file, source, target);
  const double source_diagonal = bbox_diagonal(source.mesh.V), target_diagonal = bbox_diagonal(target.mesh.V);
  MarkerFile out = file;
  double worst = 0;
  auto to_index = [&](MarkerPoint& p, int vertex, const WeldedMesh& mesh, double diagonal) {
    if (p.vertex >= 0) return;
    const double moved = (mesh.mesh.V.row(vertex).transpose() - p.position).norm();
    worst = std::max(worst, diagonal > 0 ? moved / diagonal : 0.0);
    p.vertex = mesh.to_original.empty() ? vertex : mesh.to_original[std::size_t(vertex)];
  };
  for (std::size_t i = 0; i < out.markers.size(); ++i) {
    to_index(out.markers[i].source, welded[i].source, source, source_diagonal);
    to_index(out.markers[i].target, welded[i].target, target, target_diagonal);
  }
  if (snapped) *snapped = worst;
  return out;
}

std::vector<Marker> resolve_pins(const MarkerFile& file, const WeldedMesh& source, const WeldedMesh& target) {
  const std::string& name = file.path.empty() ? std::string("pins") : file.path;
  std::vector<Marker> out;
  std::map<int, int> source_of;  // welded target -> welded source
  for (std::size_t i = 0; i < file.markers.size(); ++i) {
    const MarkerSpec& m = file.markers[i];
    const std::string where = name + ": " + label(m, i);
    const Marker r{resolve_point(m.source, source, where, "source"), resolve_point(m.target, target, where, "target")};
    auto [it, inserted] = source_of.emplace(r.target, r.source);
    if (!inserted) {
      if (it->second != r.source)
        throw CorrespondenceError(where + ": target vertex " + std::to_string(r.target) +
                                  " (welded) is already pinned to source vertex " + std::to_string(it->second) +
                                  "; a vertex can follow only one source vertex");
      continue;
    }
    out.push_back(r);
  }
  return out;
}

std::string hash_markers(const std::vector<Marker>& markers) {
  std::vector<Marker> sorted = markers;
  std::sort(sorted.begin(), sorted.end(),
            [](const Marker& a, const Marker& b) { return a.source != b.source ? a.source < b.source : a.target < b.target; });
  Hasher h;
  h.update(static_cast<long long>(sorted.size()));
  for (const Marker& m : sorted) h.update(static_cast<long long>(m.source)).update(static_cast<long long>(m.target));
  return h.hex();
}

std::string format_cons(const MarkerFile& file, const std::string& name) {
  std::string out = std::to_string(file.markers.size()) + "\n";
  for (std::size_t i = 0; i < file.markers.size(); ++i) {
    const MarkerSpec& m = file.markers[i];
    if (m.source.vertex < 0 || m.target.vertex < 0)
      throw UsageError(name + ": " + label(m, i) + " has a position " + (m.source.vertex < 0 ? "source" : "target") +
                       "; .cons holds vertex indices only (write JSON, which keeps positions, or give "
                       "--source and --target to snap positions to vertex indices)");
    out += std::to_string(m.source.vertex) + ", " + std::to_string(m.target.vertex) + "\n";
  }
  return out;
}

std::string format_markers_json(const MarkerFile& file) {
  nlohmann::ordered_json doc;
  doc["format"] = "dtx-markers";
  doc["version"] = 1;
  doc["markers"] = nlohmann::ordered_json::array();
  auto point = [](const MarkerPoint& p) {
    if (p.vertex >= 0) return nlohmann::ordered_json(p.vertex);
    return nlohmann::ordered_json::array({p.position.x(), p.position.y(), p.position.z()});
  };
  for (const MarkerSpec& m : file.markers) {
    nlohmann::ordered_json j;
    if (!m.name.empty()) j["name"] = m.name;
    j["source"] = point(m.source);
    j["target"] = point(m.target);
    doc["markers"].push_back(std::move(j));
  }
  return doc.dump(1) + "\n";
}

std::vector<Marker> marker_vertices(const MarkerFile& file, const WeldedMesh& source, const WeldedMesh& target) {
  const std::string& name = file.path.empty() ? std::string("markers") : file.path;
  std::vector<Marker> out;
  out.reserve(file.markers.size());
  for (std::size_t i = 0; i < file.markers.size(); ++i) {
    const std::string where = name + ": " + label(file.markers[i], i);
    out.push_back({resolve_point(file.markers[i].source, source, where, "source"),
                   resolve_point(file.markers[i].target, target, where, "target")});
  }
  return out;
}

namespace detail {
int resolve_marker_point(const MarkerPoint& p, const WeldedMesh& mesh, const std::string& where, const char* side) {
  return resolve_point(p, mesh, where, side);
}
}  // namespace detail

}  // namespace dtx
