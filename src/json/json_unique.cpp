#include "json_unique.h"

#include <unordered_set>
#include <vector>

#include "dtx/error.h"

namespace dtx::detail {

namespace {

using json = nlohmann::json;

// nlohmann's DOM builder with a set of keys per open object. (json::parse
// with a callback would do the same in a line, but its callback parser scans
// the whole parent container at every object's end: quadratic in a glTF's
// node or accessor count, 200 000 nodes took 13 s.)
class UniqueKeysDom {
 public:
  UniqueKeysDom(json& root, const std::string& name) : dom_(root, true), name_(name) {}

  bool null() { return dom_.null(); }
  bool boolean(bool v) { return dom_.boolean(v); }
  bool number_integer(json::number_integer_t v) { return dom_.number_integer(v); }
  bool number_unsigned(json::number_unsigned_t v) { return dom_.number_unsigned(v); }
  bool number_float(json::number_float_t v, const json::string_t& s) { return dom_.number_float(v, s); }
  bool string(json::string_t& v) { return dom_.string(v); }
  bool binary(json::binary_t& v) { return dom_.binary(v); }
  bool start_object(std::size_t n) {
    open_.emplace_back();
    return dom_.start_object(n);
  }
  bool key(json::string_t& k) {
    if (!open_.back().insert(k).second)
      throw InputError(name_ + ": duplicate key \"" + k.substr(0, 64) + "\" in one JSON object (JSON keys must be unique)");
    return dom_.key(k);
  }
  bool end_object() {
    open_.pop_back();
    return dom_.end_object();
  }
  bool start_array(std::size_t n) { return dom_.start_array(n); }
  bool end_array() { return dom_.end_array(); }
  bool parse_error(std::size_t pos, const std::string& token, const nlohmann::detail::exception& e) {
    return dom_.parse_error(pos, token, e);
  }

 private:
  nlohmann::detail::json_sax_dom_parser<json> dom_;
  const std::string& name_;
  std::vector<std::unordered_set<std::string>> open_;
};

}  // namespace

nlohmann::json parse_json_unique(std::string_view text, const std::string& name) {
  json root;
  UniqueKeysDom sax(root, name);
  json::sax_parse(text.begin(), text.end(), &sax);
  return root;
}

}  // namespace dtx::detail
