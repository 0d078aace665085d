#include "assimp_fbx_tree.h"

#include <zlib.h>

#include <cctype>
#include <cstring>
#include <limits>

#include "dtx/error.h"

namespace dtx::fbx {

namespace {

constexpr int kMaxDepth = 64;
constexpr std::uint32_t kMaxValues = 1u << 27;  // values in one array (1 GiB as doubles)
constexpr char kMagic[] = "Kaydara FBX Binary  ";

template <class T>
T load(const std::string& data, std::size_t at) {
  T v;
  std::memcpy(&v, data.data() + at, sizeof v);  // little-endian on every platform Debian builds dtx for
  return v;
}

std::size_t element_size(char e) { return e == 'd' || e == 'l' ? 8 : e == 'b' ? 1 : 4; }

}  // namespace

std::string object_name(const std::string& s) {
  const auto sep = s.find(std::string("\0\x01", 2));
  if (sep != std::string::npos) return s.substr(0, sep);
  const auto colons = s.find("::");
  if (colons != std::string::npos) return s.substr(colons + 2);
  return s;
}

Tree::Tree(std::string data, std::string file) : data_(std::move(data)), file_(std::move(file)) {
  binary_ = data_.size() >= 27 && data_.compare(0, sizeof kMagic - 1, kMagic) == 0;
  if (binary_) parse_binary();
  else parse_ascii();
}

// Binary: a record is (end offset, property count, property bytes, name
// length, name, properties, child records, a null record); offsets are 64-bit
// from version 7500.
void Tree::parse_binary() {
  const std::uint32_t version = load<std::uint32_t>(data_, 23);
  const bool wide = version >= 7500;
  const std::size_t head = wide ? 25 : 13;
  auto fail = [&](std::size_t at, const std::string& what) -> void {
    throw InputError(file_ + ": FBX record at byte " + std::to_string(at) + ": " + what);
  };
  auto word = [&](std::size_t at) -> std::uint64_t {
    return wide ? load<std::uint64_t>(data_, at) : std::uint64_t(load<std::uint32_t>(data_, at));
  };
  // Returns the record's end, or 0 at a null record (the end of a list).
  auto record = [&](auto&& self, std::size_t at, std::size_t limit, Node& out, int depth) -> std::size_t {
    if (at + head > limit) fail(at, "truncated record header");
    const std::uint64_t end = word(at), nprops = word(at + (wide ? 8 : 4)), plen = word(at + (wide ? 16 : 8));
    const std::size_t nlen = std::uint8_t(data_[at + head - 1]);
    if (end == 0 && nprops == 0 && plen == 0 && nlen == 0) return 0;
    if (depth > kMaxDepth) fail(at, "records nested deeper than " + std::to_string(kMaxDepth));
    if (end <= at || end > limit) fail(at, "end offset " + std::to_string(end) + " out of range");
    const std::size_t props = at + head + nlen;
    if (props > end || plen > end - props) fail(at, "property list runs past the record's end");
    out.name = data_.substr(at + head, nlen);
    std::size_t p = props;
    const std::size_t pend = props + std::size_t(plen);
    auto need = [&](std::size_t n) {
      if (n > pend - p) fail(at, "record '" + out.name + "': property runs past its list");
    };
    for (std::uint64_t k = 0; k < nprops; ++k) {
      need(1);
      const char t = data_[p++];
      Property prop;
      switch (t) {
        case 'S': case 'R': {
          need(4);
          const std::size_t n = load<std::uint32_t>(data_, p);
          p += 4;
          need(n);
          prop.type = 'S';
          prop.s = data_.substr(p, n);
          p += n;
          break;
        }
        case 'Y': need(2); prop.type = 'L'; prop.i = load<std::int16_t>(data_, p); p += 2; break;
        case 'C': need(1); prop.type = 'B'; prop.i = data_[p] != 0; p += 1; break;
        case 'I': need(4); prop.type = 'L'; prop.i = load<std::int32_t>(data_, p); p += 4; break;
        case 'L': need(8); prop.type = 'L'; prop.i = load<std::int64_t>(data_, p); p += 8; break;
        case 'F': need(4); prop.type = 'D'; prop.d = load<float>(data_, p); p += 4; break;
        case 'D': need(8); prop.type = 'D'; prop.d = load<double>(data_, p); p += 8; break;
        case 'f': case 'd': case 'l': case 'i': case 'b': {
          need(12);
          const std::size_t clen = load<std::uint32_t>(data_, p + 8);
          prop.type = 'A';
          prop.element = t;
          prop.at = p;
          p += 12;
          need(clen);
          p += clen;
          break;
        }
        default: fail(at, "record '" + out.name + "': unknown property type " + std::to_string(int(std::uint8_t(t))));
      }
      out.props.push_back(std::move(prop));
    }
    for (std::size_t c = pend; c < end;) {
      Node child;
      const std::size_t next = self(self, c, std::size_t(end), child, depth + 1);
      if (next == 0) break;
      out.children.push_back(std::move(child));
      c = next;
    }
    return std::size_t(end);
  };
  for (std::size_t at = 27; at < data_.size();) {
    Node n;
    const std::size_t next = record(record, at, data_.size(), n, 1);
    if (next == 0) break;
    root_.children.push_back(std::move(n));
    at = next;
  }
}

// ASCII: `Name: value, value, ... { children }`, `;` comments, arrays as
// `*N { a: v,v,... }` (FBX 7) or plain value lists (FBX 6).
void Tree::parse_ascii() {
  std::size_t p = 0, line = 1;
  const std::size_t n = data_.size();
  auto fail = [&](const std::string& what) -> void {
    throw InputError(file_ + ": FBX (ASCII) line " + std::to_string(line) + ": " + what);
  };
  auto skip = [&] {
    while (p < n) {
      const char c = data_[p];
      if (c == '\n') ++line, ++p;
      else if (std::isspace(std::uint8_t(c))) ++p;
      else if (c == ';') while (p < n && data_[p] != '\n') ++p;
      else break;
    }
  };
  auto is_word = [](char c) { return std::isalnum(std::uint8_t(c)) || c == '_' || c == '|' || c == '-' || c == '+' || c == '.'; };
  // a `Name:` at p? (then p moves past it)
  auto name = [&](std::string& out) {
    std::size_t q = p;
    while (q < n && is_word(data_[q])) ++q;
    if (q == p || q >= n || data_[q] != ':') return false;
    out = data_.substr(p, q - p);
    p = q + 1;
    return true;
  };
  auto number = [&](Property& prop) {
    std::size_t q = p;
    while (q < n && is_word(data_[q])) ++q;
    const std::string tok = data_.substr(p, q - p);
    if (tok.empty()) fail("expected a value");
    p = q;
    char* endp = nullptr;
    if (tok.find_first_of(".eE") != std::string::npos || tok == "nan" || tok == "inf" || tok == "-inf") {
      prop.type = 'D';
      prop.d = std::strtod(tok.c_str(), &endp);
    } else {
      prop.type = 'L';
      prop.i = std::strtoll(tok.c_str(), &endp, 10);
    }
    if (endp != tok.c_str() + tok.size()) {  // a bare word (T, Y, W, ...)
      prop.type = 'S';
      prop.s = tok;
    }
  };
  auto node = [&](auto&& self, Node& out, int depth) -> void {
    if (depth > kMaxDepth) fail("records nested deeper than " + std::to_string(kMaxDepth));
    for (bool first = true;; first = false) {
      skip();
      if (p >= n) return;
      const char c = data_[p];
      if (c == '{' || c == '}') break;
      if (first && c == ',') {  // an empty first value (`Content: , "..."`)
        ++p;
        skip();
      } else if (!first) {
        if (c != ',') break;
        ++p;
        skip();
      }
      Property prop;
      if (p < n && data_[p] == '"') {
        const std::size_t close = data_.find('"', p + 1);
        if (close == std::string::npos) fail("unterminated string");
        for (std::size_t k = p; k < close; ++k) line += data_[k] == '\n';
        prop.type = 'S';
        prop.s = data_.substr(p + 1, close - p - 1);
        p = close + 1;
      } else if (p < n && data_[p] == '*') {
        ++p;
        Property count;
        number(count);
        skip();
        if (p >= n || data_[p] != '{') fail("expected '{' after an array count");
        ++p;
        skip();
        std::string a;
        if (!name(a) || a != "a") fail("expected 'a:' in an array");
        prop.type = 'A';
        for (;;) {
          skip();
          if (p < n && data_[p] == '}') break;
          Property v;
          number(v);
          if (v.type == 'S') fail("array value '" + v.s + "' is not a number");
          prop.values.push_back(v.number());
          skip();
          if (p < n && data_[p] == ',') ++p;
        }
        ++p;
        if (count.type != 'L' || std::size_t(count.i) != prop.values.size())
          fail("array declares " + std::to_string(count.i) + " values and has " + std::to_string(prop.values.size()));
      } else {
        std::string probe;
        const std::size_t save = p;
        if (name(probe)) {  // the next record: this one has no properties
          p = save;
          break;
        }
        number(prop);
      }
      out.props.push_back(std::move(prop));
    }
    skip();
    if (p < n && data_[p] == '{') {
      ++p;
      for (;;) {
        skip();
        if (p >= n) fail("'" + out.name + "' is not closed");
        if (data_[p] == '}') {
          ++p;
          break;
        }
        Node child;
        if (!name(child.name)) fail("expected a record name");
        self(self, child, depth + 1);
        out.children.push_back(std::move(child));
      }
    }
  };
  for (;;) {
    skip();
    if (p >= n) break;
    Node top;
    if (!name(top.name)) fail("expected a record name");
    node(node, top, 1);
    root_.children.push_back(std::move(top));
  }
}

std::vector<double> Tree::decode(const Property& p, const std::string& record) const {
  if (!binary_) return p.values;
  const std::uint32_t count = load<std::uint32_t>(data_, p.at), encoding = load<std::uint32_t>(data_, p.at + 4),
                      clen = load<std::uint32_t>(data_, p.at + 8);
  const std::size_t size = element_size(p.element);
  const std::string what = file_ + ": FBX record '" + record + "': array of " + std::to_string(count) + " values";
  // Every size is checked before anything is allocated (found by fuzz_fbx: a
  // 100 KB file declaring 3.9 GB of raw values). zlib inflates at most
  // ~1032:1, so a larger declared size is a lie; and no FBX array dtx reads
  // comes near kMaxValues.
  if (encoding > 1) throw InputError(what + ": unknown encoding " + std::to_string(encoding));
  if (count > kMaxValues || count > std::numeric_limits<std::uint32_t>::max() / size ||
      (encoding == 1 && std::uint64_t(count) * size > 1100 * std::uint64_t(clen) + 64))
    throw InputError(what + " in " + std::to_string(clen) + " bytes is too large");
  if (encoding == 0 && clen != std::uint64_t(count) * size)
    throw InputError(what + " has " + std::to_string(clen) + " bytes");
  std::string raw(std::size_t(count) * size, '\0');
  const char* src = data_.data() + p.at + 12;
  if (encoding == 0) {
    std::memcpy(raw.data(), src, raw.size());
  } else {
    uLongf out = uLongf(raw.size());
    if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &out, reinterpret_cast<const Bytef*>(src), uLong(clen)) != Z_OK ||
        out != raw.size())
      throw InputError(what + ": its zlib data does not inflate to that size");
  }
  std::vector<double> v(count);
  for (std::size_t k = 0; k < count; ++k) {
    switch (p.element) {
      case 'f': v[k] = load<float>(raw, k * 4); break;
      case 'd': v[k] = load<double>(raw, k * 8); break;
      case 'l': v[k] = double(load<std::int64_t>(raw, k * 8)); break;
      case 'i': v[k] = load<std::int32_t>(raw, k * 4); break;
      default: v[k] = raw[k] != 0; break;
    }
  }
  return v;
}

std::vector<double> Tree::numbers(const Node& n) const {
  for (const Property& p : n.props)
    if (p.type == 'A') return decode(p, n.name);
  std::vector<double> v;
  for (const Property& p : n.props)
    if (p.type == 'L' || p.type == 'D') v.push_back(p.number());
  return v;
}

}  // namespace dtx::fbx
