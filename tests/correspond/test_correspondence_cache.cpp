#include <filesystem>
#include <fstream>
#include <thread>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "dtx/atomic_file.h"
#include "dtx/correspondence_cache.h"
#include "dtx/error.h"
#include "fixtures.h"

using namespace dtx;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

struct Case {
  TriMesh src = test::icosphere(2);
  TriMesh tgt;
  std::vector<Marker> markers;
  CorrespondOptions options;
  Case() {
    tgt = test::icosphere(1);
    tgt.V.col(0) *= 1.3;
    for (int v = 0; v < 12; ++v) markers.push_back({v, v});
  }
  CorrespondenceKey key() const { return correspondence_key(src, tgt, markers, options); }
};

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dtx_test_correspond_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}

}  // namespace

TEST_CASE("correspondence file round-trips pairs, fitted source and report figures", "[correspond][cache]") {
  const Case c;
  const fs::path dir = temp_dir("roundtrip");
  const CorrespondResult r = correspond(c.src, c.tgt, c.markers, c.options);
  const std::string path = (dir / "a.dtxcorr").string();
  write_correspondence(path, r, c.src, c.tgt, c.markers, c.options);
  const CorrespondResult back = read_correspondence(path, c.key());
  CHECK(back.pairs == r.pairs);
  CHECK(back.fitted == r.fitted);  // exact bits
  CHECK(back.report.from_cache);
  CHECK(back.report.pairs == r.report.pairs);
  CHECK(back.report.mean_distance == r.report.mean_distance);
  CHECK(back.report.target_fallback == r.report.target_fallback);
  CHECK(load_correspondence(path, c.src, c.tgt).pairs == r.pairs);
  CorrespondenceKey k;
  read_correspondence_unchecked(path, &k);
  CHECK(nlohmann::json::parse(k.parameters_text) == nlohmann::json::parse(parameters_json(c.options)));
  fs::remove_all(dir);
}

TEST_CASE("a correspondence file made for other inputs is refused, naming the input", "[correspond][cache]") {
  Case c;
  const fs::path dir = temp_dir("stale");
  const std::string path = (dir / "a.dtxcorr").string();
  write_correspondence(path, correspond(c.src, c.tgt, c.markers, c.options), c.key());
  REQUIRE_NOTHROW(read_correspondence(path, c.key()));
  SECTION("source mesh") {
    Case d = c;
    d.src.V(3, 1) += 1e-9;
    CHECK_THROWS_AS(read_correspondence(path, d.key()), CorrespondenceError);
    CHECK_THROWS_WITH(read_correspondence(path, d.key()), Contains(path) && Contains("different source mesh"));
    CHECK_THROWS_WITH(load_correspondence(path, d.src, d.tgt), Contains("different source mesh"));
  }
  SECTION("target mesh") {
    Case d = c;
    d.tgt.F.row(0) = d.tgt.F.row(0).reverse().eval();
    CHECK_THROWS_WITH(read_correspondence(path, d.key()), Contains("different target mesh"));
    CHECK_THROWS_WITH(load_correspondence(path, d.src, d.tgt), Contains("different target mesh"));
  }
  SECTION("markers") {
    Case d = c;
    d.markers.pop_back();
    CHECK_THROWS_WITH(read_correspondence(path, d.key()), Contains("different markers"));
  }
  SECTION("parameters") {
    Case d = c;
    d.options.threshold = 1.5;
    CHECK_THROWS_WITH(read_correspondence(path, d.key()), Contains("different parameters"));
    Case e = c;
    e.options.w_closest.back() = 4000;
    CHECK_THROWS_WITH(read_correspondence(path, e.key()), Contains("different parameters"));
    Case t = c;
    t.options.threads = 1;  // not a parameter of the result
    CHECK_NOTHROW(read_correspondence(path, t.key()));
  }
  fs::remove_all(dir);
}

TEST_CASE("truncated or corrupted correspondence files are refused", "[correspond][cache]") {
  const Case c;
  const fs::path dir = temp_dir("corrupt");
  const std::string path = (dir / "a.dtxcorr").string();
  write_correspondence(path, correspond(c.src, c.tgt, c.markers, c.options), c.key());
  const std::string good = read_file(path);
  const std::size_t header_end = good.find('\n', good.find('\n') + 1);
  const std::string bad = (dir / "bad.dtxcorr").string();
  auto refuse = [&](const std::string& bytes, const std::string& words) {
    write_bytes(bad, bytes);
    CHECK_THROWS_AS(read_correspondence(bad, c.key()), InputError);
    CHECK_THROWS_WITH(read_correspondence(bad, c.key()), Contains(bad) && Contains(words));
  };
  refuse(good.substr(0, good.size() - 1), "truncated");
  refuse(good.substr(0, header_end + 9), "truncated");
  refuse(good.substr(0, header_end - 5), "truncated");
  refuse(good.substr(0, 10), "not a dtx correspondence file");
  refuse(good + "x", "unexpected bytes");
  refuse("", "not a dtx correspondence file");
  std::string flip = good;
  flip[header_end + 1 + (good.size() - header_end) / 2] ^= 0x10;
  refuse(flip, "payload checksum");
  flip = good;
  flip[header_end - 20] ^= 0x01;
  refuse(flip, "header checksum");
  CHECK_THROWS_AS(read_correspondence((dir / "missing.dtxcorr").string(), c.key()), InputError);
  fs::remove_all(dir);
}

TEST_CASE("load_or_compute computes once, reuses, and replaces a damaged entry", "[correspond][cache]") {
  const Case c;
  const fs::path dir = temp_dir("cache") / "nested";
  Diagnostics diag;
  const CorrespondResult first = load_or_compute(dir.string(), c.src, c.tgt, c.markers, c.options, &diag);
  CHECK_FALSE(first.report.from_cache);
  const fs::path entry = dir / cache_key(c.key());
  REQUIRE(fs::exists(entry));
  CHECK(entry.filename().string().rfind("corr-", 0) == 0);
  const CorrespondResult second = load_or_compute(dir.string(), c.src, c.tgt, c.markers, c.options, &diag);
  CHECK(second.report.from_cache);
  CHECK(second.pairs == first.pairs);
  CHECK(diag.warnings().empty());

  // Other parameters: another entry, the first stays.
  CorrespondOptions o = c.options;
  o.threshold = 2;
  CHECK(cache_key(correspondence_key(c.src, c.tgt, c.markers, o)) != entry.filename().string());
  CHECK_FALSE(load_or_compute(dir.string(), c.src, c.tgt, c.markers, o, &diag).report.from_cache);
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator()) == 2);

  // Damaged entry: warned about, recomputed, rewritten valid.
  const std::string bytes = read_file(entry.string());
  write_bytes(entry, bytes.substr(0, bytes.size() / 2));
  const CorrespondResult third = load_or_compute(dir.string(), c.src, c.tgt, c.markers, c.options, &diag);
  CHECK_FALSE(third.report.from_cache);
  CHECK(third.pairs == first.pairs);
  REQUIRE(diag.warnings().size() == 1);
  CHECK(diag.warnings()[0].find("truncated") != std::string::npos);
  CHECK(read_file(entry.string()) == bytes);
  fs::remove_all(dir.parent_path());
}

TEST_CASE("load_or_compute: concurrent workers sharing a cache folder all get valid results", "[correspond][cache]") {
  const Case c;
  const fs::path dir = temp_dir("concurrent");
  const CorrespondResult ref = correspond(c.src, c.tgt, c.markers, c.options);
  std::vector<CorrespondResult> results(4);
  std::vector<std::thread> workers;
  for (int i = 0; i < 4; ++i)
    workers.emplace_back([&, i] { results[i] = load_or_compute(dir.string(), c.src, c.tgt, c.markers, c.options); });
  for (auto& w : workers) w.join();
  for (const auto& r : results) CHECK(r.pairs == ref.pairs);
  CHECK(read_correspondence((dir / cache_key(c.key())).string(), c.key()).pairs == ref.pairs);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  CHECK(files == 1);  // no temporaries left behind
  fs::remove_all(dir);
}

TEST_CASE("the correspondence header and a markers file validate against their JSON schemas", "[correspond][cache]") {
  // Uses Python's jsonschema (draft 2020-12) when installed; the schemas are data, not code.
  // python3-jsonschema is installed by scripts/deps.sh; without it this fails.
  REQUIRE(std::system("python3 -c 'import jsonschema' >/dev/null 2>&1") == 0);
  const Case c;
  const fs::path dir = temp_dir("schema");
  const std::string path = (dir / "a.dtxcorr").string();
  write_correspondence(path, correspond(c.src, c.tgt, c.markers, c.options), c.key());
  const std::string bytes = read_file(path);
  const std::size_t a = bytes.find('\n'), b = bytes.find('\n', a + 1);
  write_bytes(dir / "header.json", bytes.substr(a + 1, b - a - 1));
  write_bytes(dir / "markers.json", R"({"format": "dtx-markers", "version": 1,
      "markers": [{"name": "n", "source": 1, "target": [0, 1, 2]}, {"source": [1, 2, 3], "target": 4}]})");
  write_bytes(dir / "bad_markers.json", R"({"markers": [{"source": 1, "tagret": 2}]})");
  const std::string script = (dir / "check.py").string();
  write_bytes(script, R"(import json, sys, jsonschema
V = jsonschema.Draft202012Validator
def check(schema, doc):
    s = json.load(open(schema)); V.check_schema(s)
    return V(s).is_valid(json.load(open(doc)))
src, d = sys.argv[1], sys.argv[2]
ok = check(src + "/schemas/correspondence.schema.json", d + "/header.json")
ok = ok and check(src + "/schemas/markers.schema.json", d + "/markers.json")
ok = ok and not check(src + "/schemas/markers.schema.json", d + "/bad_markers.json")
sys.exit(0 if ok else 1)
)");
  const std::string cmd = "python3 '" + script + "' '" + DTX_SOURCE_DIR + "' '" + dir.string() + "'";
  CHECK(std::system(cmd.c_str()) == 0);
  fs::remove_all(dir);
}
