// The FBX record tree (src/read/assimp_fbx_tree.h): binary and ASCII give the
// same records and numbers for the same file; malformed records are input
// errors naming the file and where.
#include <catch2/catch.hpp>
#include <sys/resource.h>
#include <unistd.h>

#include <cstring>
#include <fstream>

#include "dtx/error.h"
#include "read/assimp_fbx_tree.h"
#include "read/expect_error.h"

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Same record names, the same object names and numbers, recursively (the
// ASCII file leaves out the binary-only FileId).
void same(const dtx::fbx::Tree& ta, const dtx::fbx::Node& a, const dtx::fbx::Tree& tb, const dtx::fbx::Node& b,
          long& numbers) {
  INFO("record '" << a.name << "'");
  REQUIRE(a.name == b.name);
  REQUIRE(a.props.size() == b.props.size());
  for (std::size_t k = 0; k < a.props.size(); ++k) {
    if (a.props[k].type == 'S') {
      REQUIRE(b.props[k].type == 'S');
      CHECK(dtx::fbx::object_name(a.props[k].s) == dtx::fbx::object_name(b.props[k].s));
    }
  }
  const std::vector<double> na = ta.numbers(a), nb = tb.numbers(b);
  REQUIRE(na.size() == nb.size());
  for (std::size_t k = 0; k < na.size(); ++k) CHECK(na[k] == nb[k]);
  numbers += long(na.size());
  std::vector<const dtx::fbx::Node*> ca, cb;
  for (const auto& c : a.children)
    if (c.name != "FileId") ca.push_back(&c);
  for (const auto& c : b.children) cb.push_back(&c);
  REQUIRE(ca.size() == cb.size());
  for (std::size_t k = 0; k < ca.size(); ++k) same(ta, *ca[k], tb, *cb[k], numbers);
}

}  // namespace

TEST_CASE("fbx tree: a binary FBX and its ASCII rewrite give the same records", "[read][fbx]") {
  const std::string d = std::string(DTX_TEST_DATA);
  for (auto [bin, ascii] : {std::pair<const char*, const char*>{"/fbx/blender440_shape_weight_anim_7400_binary.fbx",
                                                                "/fbx_derived/blender440_shape_weight_anim_7400_ascii.fbx"},
                            {"/fbx/maya_game_sausage_7500_binary_wiggle.fbx",
                             "/fbx_derived/maya_game_sausage_7500_wiggle_ascii.fbx"}}) {
    INFO(bin);
    const dtx::fbx::Tree b(slurp(d + bin), bin), a(slurp(d + ascii), ascii);
    CHECK(b.binary());
    CHECK(!a.binary());
    long numbers = 0;
    same(b, b.root(), a, a.root(), numbers);
    CHECK(numbers > 1000);
  }
  // the shapes of the Blender file, as its exporter wrote them
  const dtx::fbx::Tree t(slurp(d + "/fbx/blender440_shape_weight_anim_7400_binary.fbx"), "b.fbx");
  const dtx::fbx::Node* objects = t.root().child("Objects");
  REQUIRE(objects);
  int shapes = 0;
  for (const auto& o : objects->children)
    if (o.name == "Geometry" && o.props.size() == 3 && o.props[2].s == "Shape") {
      ++shapes;
      CHECK(t.numbers(*o.child("Indexes")).size() == 4);
      CHECK(t.numbers(*o.child("Vertices")).size() == 12);
    }
  CHECK(shapes == 2);
}

TEST_CASE("fbx tree: malformed records are input errors naming the file and the place", "[read][fbx]") {
  std::string bin = slurp(std::string(DTX_TEST_DATA) + "/fbx/blender440_shape_weight_anim_7400_binary.fbx");
  // the first record's end offset past the file
  std::string past = bin;
  const std::uint32_t huge = 0x7fffffff;
  std::memcpy(past.data() + 27, &huge, 4);
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::fbx::Tree(past, "x.fbx"); },
                                                 "x.fbx: FBX record at byte 27: end offset");
  // a compressed array whose bytes are not zlib: found when it is read
  const dtx::fbx::Tree t(bin, "y.fbx");
  std::string record;
  std::size_t at = 0;
  std::uint32_t count = 0;
  auto find = [&](auto&& self, const dtx::fbx::Node& n) -> void {
    for (const auto& p : n.props) {
      std::uint32_t encoding = 0;
      if (p.type == 'A' && !at) std::memcpy(&encoding, bin.data() + p.at + 4, 4);
      if (encoding == 1) at = p.at, record = n.name, std::memcpy(&count, bin.data() + p.at, 4);
    }
    for (const auto& c : n.children) self(self, c);
  };
  find(find, t.root());
  REQUIRE(at > 0);
  std::string broken = bin;
  broken[at + 12] = char(0xff), broken[at + 13] = char(0xff);
  const dtx::fbx::Tree tb(broken, "z.fbx");
  bool thrown = false;
  auto decode_all = [&](auto&& self, const dtx::fbx::Node& n) -> void {
    if (n.name == record) {
      try {
        tb.numbers(n);
      } catch (const dtx::InputError& e) {
        CHECK(std::string(e.what()).find("z.fbx: FBX record '" + record + "': array of " + std::to_string(count) +
                                         " values: its zlib data does not inflate") != std::string::npos);
        thrown = true;
      }
    }
    for (const auto& c : n.children) self(self, c);
  };
  decode_all(decode_all, tb.root());
  CHECK(thrown);
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::fbx::Tree("Objects:  {\n\tGeometry: 1, \"a\" {\n", "w.fbx"); },
                                                 "w.fbx: FBX (ASCII) line 3: 'Geometry' is not closed");
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::fbx::Tree("A: *3 {\n a: 1,2\n}\n", "v.fbx"); },
                                                 "v.fbx: FBX (ASCII) line 3: array declares 3 values and has 2");
}

TEST_CASE("fbx tree: ASCII forms: bare words, an empty first value, comments, records without properties", "[read][fbx]") {
  const dtx::fbx::Tree t("; comment\nVideo: 7, \"Video::tex\", \"Clip\" {\n\tContent: , \"aGVsbG8=\"\n"
                         "\tShading: T\n\tP: \"x\", \"double\", \"\", \"A\",1.5e2,-3 ; trailing\n\tEmpty:  {\n\t}\n}\n",
                         "a.fbx");
  const dtx::fbx::Node* video = t.root().child("Video");
  REQUIRE(video);
  CHECK(dtx::fbx::object_name(video->props[1].s) == "tex");
  REQUIRE(video->child("Content"));
  REQUIRE(video->child("Content")->props.size() == 1);
  CHECK(video->child("Content")->props[0].s == "aGVsbG8=");
  CHECK(video->child("Shading")->props[0].s == "T");
  CHECK(t.numbers(*video->child("P")) == std::vector<double>{150.0, -3.0});
  REQUIRE(video->child("Empty"));
  CHECK(video->child("Empty")->props.empty());
}

TEST_CASE("fbx tree: an array's declared size is checked before anything is allocated (fuzz_fbx)", "[read][fbx]") {
  // fuzz_fbx's finding: a 100 KB file whose array header declared 3.9 GB of
  // raw values (an uncompressed or unknown encoding) made the decoder allocate
  // them before it compared the size with the bytes present.
  const std::string bin = slurp(std::string(DTX_TEST_DATA) + "/fbx/blender440_shape_weight_anim_7400_binary.fbx");
  const dtx::fbx::Tree t(bin, "a.fbx");
  std::size_t at = 0;
  std::string record;
  auto find = [&](auto&& self, const dtx::fbx::Node& n) -> void {
    for (const auto& p : n.props)
      if (p.type == 'A' && !at && p.element == 'd') at = p.at, record = n.name;
    for (const auto& c : n.children) self(self, c);
  };
  find(find, t.root());
  REQUIRE(at > 0);
  // With the address space capped 512 MiB above what the process uses, an
  // allocation of the declared size would throw std::bad_alloc, not InputError.
  rlimit old{};
  REQUIRE(getrlimit(RLIMIT_AS, &old) == 0);
  long pages = 0;
  std::ifstream("/proc/self/statm") >> pages;
  rlimit capped = old;
  capped.rlim_cur = rlim_t(pages) * rlim_t(sysconf(_SC_PAGESIZE)) + (rlim_t(1) << 29);
  if (old.rlim_cur != RLIM_INFINITY && old.rlim_cur < capped.rlim_cur) capped.rlim_cur = old.rlim_cur;
  auto decode_with = [&](std::uint32_t count, std::uint32_t encoding, const std::string& want) {
    std::string bad = bin;
    std::memcpy(bad.data() + at, &count, 4);
    std::memcpy(bad.data() + at + 4, &encoding, 4);
    const dtx::fbx::Tree tb(bad, "b.fbx");
    bool thrown = false;
    auto decode_all = [&](auto&& self, const dtx::fbx::Node& n) -> void {
      if (n.name == record && !thrown) {
        REQUIRE(setrlimit(RLIMIT_AS, &capped) == 0);
        try {
          tb.numbers(n);
        } catch (const dtx::InputError& e) {
          thrown = true;
          CHECK_THAT(e.what(), Catch::Contains("b.fbx: FBX record '" + record + "': array of " +
                                               std::to_string(count) + " values" + want));
        } catch (...) {
          setrlimit(RLIMIT_AS, &old);
          throw;
        }
        REQUIRE(setrlimit(RLIMIT_AS, &old) == 0);
      }
      for (const auto& c : n.children) self(self, c);
    };
    decode_all(decode_all, tb.root());
    CHECK(thrown);
  };
  decode_with(0x1fffffffu, 0, " in ");           // 4 GiB of doubles: more values than any array dtx reads
  decode_with(0x07ffffffu, 0, " has ");          // 1 GiB declared, the bytes present are far fewer
  decode_with(0x07ffffffu, 2, ": unknown encoding 2");
}
