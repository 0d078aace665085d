// The marker editor's server (docs/markers.md, "The editor"): cpp-httplib on
// 127.0.0.1, every request checked for the session token and the Host header
// before routing; the page and three.js come from editor_assets().

#include <sys/random.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "editor_assets.h"
#include "json_unique.h"
#include "dtx/atomic_file.h"
#include "dtx/correspond.h"
#include "dtx/editor.h"
#include "dtx/error.h"

// After Eigen: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen's
// parameters of that name.
#include <httplib.h>

namespace dtx {

namespace {

using json = nlohmann::ordered_json;

constexpr const char* kLoopback = "127.0.0.1";
constexpr const char* kTokenPlaceholder = "__DTX_TOKEN__";

// Equal strings in time independent of where they differ (the token).
bool same_secret(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

// Little-endian as the page's typed arrays read it (every host dtx builds on).
template <class T>
void append(std::string& out, T value) {
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  out.append(b, sizeof(T));
}

// uint32 #V, uint32 #F, float32 V (#V x 3), uint32 F (#F x 3).
std::string mesh_binary(const TriMesh& m) {
  std::string out;
  out.reserve(8 + 12 * static_cast<std::size_t>(m.V.rows() + m.F.rows()));
  append(out, static_cast<std::uint32_t>(m.V.rows()));
  append(out, static_cast<std::uint32_t>(m.F.rows()));
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    for (int k = 0; k < 3; ++k) append(out, static_cast<float>(m.V(i, k)));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) append(out, static_cast<std::uint32_t>(m.F(f, k)));
  return out;
}

json side_json(const std::string& path, const WeldedMesh& w) {
  const SymmetryPlane plane = symmetry_plane(w.mesh);
  return {{"path", path},
          {"vertices", w.mesh.V.rows()},
          {"triangles", w.mesh.F.rows()},
          {"diagonal", bbox_diagonal(w.mesh.V)},
          {"symmetry", {{"axis", plane.axis}, {"offset", plane.offset}, {"score", plane.score}}}};
}

json pair_json(const EditorPair& p) {
  json j = {{"source", p.source}, {"target", p.target}};
  if (!p.name.empty()) j["name"] = p.name;
  return j;
}

// {"pairs": [{"source": S, "target": T, "name"?: N}, ...]} from the page.
std::vector<EditorPair> parse_pairs(const std::string& body) {
  nlohmann::json j;
  try {
    j = detail::parse_json_unique(body, "request");
  } catch (const nlohmann::json::exception& e) {
    throw InputError(std::string("request: not JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("pairs") || !j["pairs"].is_array())
    throw InputError("request: expected {\"pairs\": [...]}");
  std::vector<EditorPair> pairs;
  for (const auto& p : j["pairs"]) {
    if (!p.is_object() || !p.contains("source") || !p.contains("target") || !p["source"].is_number_integer() ||
        !p["target"].is_number_integer())
      throw InputError("request: each pair needs integer \"source\" and \"target\" vertices");
    EditorPair e{p["source"].get<int>(), p["target"].get<int>(), ""};
    if (p.contains("name") && p["name"].is_string()) e.name = p["name"].get<std::string>();
    pairs.push_back(std::move(e));
  }
  return pairs;
}

json check_json(const MarkerCheck& c) {
  json entries = json::array();
  auto idx = [](int i) { return i >= 0 ? json(i) : json(nullptr); };
  for (const MarkerCheckEntry& e : c.entries)
    entries.push_back({{"residual", e.residual},
                       {"flagged", e.flagged()},
                       {"outlier", e.outlier},
                       {"duplicate_of", idx(e.duplicate_of)},
                       {"conflict_with", idx(e.conflict_with)},
                       {"shares_target_with", idx(e.shares_target_with)},
                       {"near_duplicate_of", idx(e.near_duplicate_of)}});
  return {{"distinct", c.distinct},
          {"scale", c.scale},
          {"median_residual", c.median_residual},
          {"max_residual", c.max_residual},
          {"outlier_limit", c.outlier_limit},
          {"flagged", c.flagged()},
          {"outliers", c.outliers},
          {"duplicates", c.duplicates},
          {"conflicts", c.conflicts},
          {"shared_targets", c.shared_targets},
          {"near_duplicates", c.near_duplicates},
          {"entries", std::move(entries)}};
}

void reply(httplib::Response& res, int status, const json& j) {
  res.status = status;
  res.set_content(j.dump(), "application/json");
}

}  // namespace

std::string random_token(int bytes) {
  std::string raw(static_cast<std::size_t>(bytes), '\0');
  std::size_t got = 0;
  while (got < raw.size()) {
    const ssize_t n = ::getrandom(raw.data() + got, raw.size() - got, 0);
    if (n <= 0) throw ResourceError("random_token: the OS gave no random bytes (getrandom)");
    got += static_cast<std::size_t>(n);
  }
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned char c : raw) {
    out += hex[c >> 4];
    out += hex[c & 15];
  }
  return out;
}

std::vector<EditorPair> editor_pairs(const MarkerFile& markers, const WeldedMesh& source, const WeldedMesh& target) {
  const std::vector<Marker> ends = marker_vertices(markers, source, target);
  std::vector<EditorPair> out;
  for (std::size_t i = 0; i < ends.size(); ++i) out.push_back({ends[i].source, ends[i].target, markers.markers[i].name});
  return out;
}

MarkerFile pairs_to_markers(const std::vector<EditorPair>& pairs, const WeldedMesh& source, const WeldedMesh& target,
                            const std::string& name) {
  MarkerFile file;
  file.path = name;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const EditorPair& p = pairs[i];
    for (auto [v, mesh, side] : {std::tuple{p.source, &source, "source"}, std::tuple{p.target, &target, "target"}})
      if (v < 0 || v >= mesh->mesh.V.rows())
        throw CorrespondenceError(name + ": pair " + std::to_string(i) + ": " + side + " vertex " + std::to_string(v) +
                                  " is out of range (the " + side + " mesh has " +
                                  std::to_string(mesh->mesh.V.rows()) + " welded vertices)");
    MarkerSpec m;
    m.name = p.name;
    m.source.position = source.mesh.V.row(p.source).transpose();
    m.target.position = target.mesh.V.row(p.target).transpose();
    file.markers.push_back(std::move(m));
  }
  return file;
}

struct MarkerEditor::Impl {
  WeldedMesh source, target;
  std::vector<EditorPair> initial;
  EditorSettings settings;
  std::string token = random_token(16);  // 128 bits
  httplib::Server server;
  std::thread thread;
  int port = 0;

  std::mutex mutex;  // guards stopped, done
  std::condition_variable cv;
  bool stopped = false, done = false;
  std::atomic<int> saves{0};

  std::mutex fit_mutex;  // one fit at a time; guards fit_result
  std::string fit_result;
  std::string source_bin, target_bin;
  json session;

  bool allowed(const httplib::Request& req) const;
  void routes();
  json fit(const std::vector<EditorPair>& pairs);
  json save(const std::vector<EditorPair>& pairs);
  void finish(bool by_page);
};

bool MarkerEditor::Impl::allowed(const httplib::Request& req) const {
  const std::string p = std::to_string(port);
  // DNS rebinding: a foreign name resolving to 127.0.0.1 still sends its own Host.
  const std::string host = req.get_header_value("Host");
  if (host != std::string(kLoopback) + ":" + p && host != "localhost:" + p) return false;
  // A browser sends Origin on cross-origin requests and on POSTs; it must be us.
  if (req.has_header("Origin")) {
    const std::string origin = req.get_header_value("Origin");
    if (origin != "http://" + std::string(kLoopback) + ":" + p && origin != "http://localhost:" + p) return false;
  }
  const std::string given = req.has_header("X-Dtx-Token") ? req.get_header_value("X-Dtx-Token")
                                                          : req.get_param_value("token");
  return same_secret(given, token);
}

json MarkerEditor::Impl::fit(const std::vector<EditorPair>& pairs) {
  const MarkerFile file = pairs_to_markers(pairs, source, target, "markers");
  const MarkerCheck c = check_markers(file, source, target);
  json out = {{"ok", true}, {"check", check_json(c)}};
  CorrespondResult r = correspond(source.mesh, target.mesh, c.fit_markers);
  const std::vector<double> d = surface_distances(r.fitted, target.mesh);
  const double unit = bbox_diagonal(target.mesh.V);
  std::string bin;
  bin.reserve(16 * d.size());
  for (Eigen::Index i = 0; i < r.fitted.rows(); ++i)
    for (int k = 0; k < 3; ++k) append(bin, static_cast<float>(r.fitted(i, k)));
  for (double x : d) append(bin, static_cast<float>(x / unit));
  fit_result = std::move(bin);
  const CorrespondReport& f = r.report;
  out["fit"] = {{"mean_distance", f.mean_distance},       {"max_distance", f.max_distance},
                {"flipped_triangles", f.flipped_triangles}, {"pairs", f.pairs},
                {"source_unmatched", f.source_unmatched}, {"target_fallback", f.target_fallback},
                {"seconds", f.total_seconds}};
  return out;
}

json MarkerEditor::Impl::save(const std::vector<EditorPair>& pairs) {
  MarkerFile file = pairs_to_markers(pairs, source, target, settings.output);
  resolve_markers(file, source, target);  // what is saved must be usable: >= 3 distinct, non-collinear
  write_file_atomic(settings.output, format_markers_json(file));
  ++saves;
  return {{"ok", true}, {"path", settings.output}, {"markers", file.markers.size()}, {"saves", saves.load()}};
}

void MarkerEditor::Impl::finish(bool by_page) {
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (by_page) done = true;
    stopped = true;
  }
  cv.notify_all();
}

void MarkerEditor::Impl::routes() {
  server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Referrer-Policy", "no-referrer");
    res.set_header("X-Frame-Options", "DENY");
    if (allowed(req)) return httplib::Server::HandlerResponse::Unhandled;
    res.status = 403;
    res.set_content("403 forbidden: this dtx markers edit session needs its token and its own address\n",
                    "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  for (const detail::EditorAsset& a : detail::editor_assets()) {
    server.Get(std::string(a.path), [this, &a](const httplib::Request&, httplib::Response& res) {
      std::string body(a.bytes);
      if (a.path == "/")  // the page's import map and scripts carry the token
        for (std::size_t at; (at = body.find(kTokenPlaceholder)) != std::string::npos;)
          body.replace(at, std::strlen(kTokenPlaceholder), token);
      res.set_header("ETag", "\"" + std::string(detail::editor_assets_hash()).substr(0, 16) + "\"");
      res.set_content(body, std::string(a.mime).c_str());
    });
  }
  server.Get("/api/session", [this](const httplib::Request&, httplib::Response& res) { reply(res, 200, session); });
  server.Get("/api/mesh/source", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(source_bin, "application/octet-stream");
  });
  server.Get("/api/mesh/target", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(target_bin, "application/octet-stream");
  });
  server.Get("/api/fit/result", [this](const httplib::Request&, httplib::Response& res) {
    std::lock_guard<std::mutex> lock(fit_mutex);
    if (fit_result.empty()) return reply(res, 404, {{"ok", false}, {"error", "no fit yet"}});
    res.set_content(fit_result, "application/octet-stream");
  });
  // A failed fit or save is an answer for the page (ok: false and the
  // message), never a failure of the server.
  auto guarded = [](auto work) {
    return [work](const httplib::Request& req, httplib::Response& res) {
      try {
        reply(res, 200, work(req));
      } catch (const InputError& e) {
        reply(res, 400, {{"ok", false}, {"kind", "input"}, {"error", e.what()}});
      } catch (const Error& e) {
        reply(res, 422, {{"ok", false}, {"kind", error_kind_name(e.kind())}, {"error", e.what()}});
      } catch (const std::exception& e) {
        reply(res, 500, {{"ok", false}, {"kind", "internal"}, {"error", e.what()}});
      }
    };
  };
  server.Post("/api/fit", guarded([this](const httplib::Request& req) {
                const std::vector<EditorPair> pairs = parse_pairs(req.body);
                std::lock_guard<std::mutex> lock(fit_mutex);
                return fit(pairs);
              }));
  server.Post("/api/save", guarded([this](const httplib::Request& req) { return save(parse_pairs(req.body)); }));
  server.Post("/api/done", [this](const httplib::Request&, httplib::Response& res) {
    reply(res, 200, {{"ok", true}, {"saves", saves.load()}});
    finish(true);
  });
}

MarkerEditor::MarkerEditor(WeldedMesh source, WeldedMesh target, std::vector<EditorPair> initial,
                           EditorSettings settings)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.source = std::move(source);
  s.target = std::move(target);
  s.settings = std::move(settings);
  pairs_to_markers(initial, s.source, s.target, "initial markers");  // range check
  s.initial = std::move(initial);
  s.source_bin = mesh_binary(s.source.mesh);
  s.target_bin = mesh_binary(s.target.mesh);
  json markers = json::array();
  for (const EditorPair& p : s.initial) markers.push_back(pair_json(p));
  s.session = {{"format", "dtx-markers-edit"},
               {"source", side_json(s.settings.source, s.source)},
               {"target", side_json(s.settings.target, s.target)},
               {"output", s.settings.output},
               {"markers", std::move(markers)}};
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let a
  // second process bind the same port and take the page's connections.
  s.server.set_socket_options([](int sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  s.server.set_keep_alive_timeout(1);  // stop() waits for idle keep-alive connections
  s.server.set_payload_max_length(64u << 20);
  s.routes();
}

MarkerEditor::~MarkerEditor() {
  stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

void MarkerEditor::start() {
  Impl& s = *impl_;
  if (s.settings.port > 0) {
    if (!s.server.bind_to_port(kLoopback, s.settings.port))
      throw UsageError("--port " + std::to_string(s.settings.port) + ": cannot listen on 127.0.0.1 (in use?)");
    s.port = s.settings.port;
  } else {
    s.port = s.server.bind_to_any_port(kLoopback);
    if (s.port <= 0) throw UsageError("dtx markers edit: cannot listen on 127.0.0.1");
  }
  s.thread = std::thread([&s] {
    s.server.listen_after_bind();
    s.finish(false);
  });
  // httplib's stop() does nothing before its loop runs: wait for it, so that
  // a stop() right after start() is not lost (and wait() would never return).
  while (!s.server.is_running()) {
    {
      std::lock_guard<std::mutex> lock(s.mutex);
      if (s.stopped) break;  // the loop ended already
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

void MarkerEditor::wait() {
  Impl& s = *impl_;
  {
    std::unique_lock<std::mutex> lock(s.mutex);
    s.cv.wait(lock, [&] { return s.stopped; });
  }
  s.server.stop();
  if (s.thread.joinable()) s.thread.join();
}

void MarkerEditor::stop() {
  impl_->server.stop();
  impl_->finish(false);
}

bool MarkerEditor::done() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->done;
}
int MarkerEditor::port() const { return impl_->port; }
const std::string& MarkerEditor::token() const { return impl_->token; }
std::string MarkerEditor::url() const {
  return "http://" + std::string(kLoopback) + ":" + std::to_string(impl_->port) + "/?token=" + impl_->token;
}
int MarkerEditor::saves() const { return impl_->saves.load(); }

}  // namespace dtx
