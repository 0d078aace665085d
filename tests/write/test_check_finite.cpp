// The last check before a glTF leaves dtx: every value finite and a float.
#include <catch2/catch.hpp>

#include <cstring>
#include <limits>
#include <stdexcept>

#include "dtx/error.h"
#include "write/buffer_builder.h"
#include "write/check_finite.h"

namespace {

tinygltf::Model one_accessor(const std::vector<float>& values) {
  tinygltf::Model m;
  tinygltf::Buffer b;
  b.data.resize(values.size() * 4);
  std::memcpy(b.data.data(), values.data(), b.data.size());
  m.buffers.push_back(b);
  tinygltf::BufferView v;
  v.buffer = 0;
  v.byteLength = b.data.size();
  m.bufferViews.push_back(v);
  tinygltf::Accessor a;
  a.bufferView = 0;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = TINYGLTF_TYPE_VEC3;
  a.count = values.size() / 3;
  a.name = "deltas";
  m.accessors.push_back(a);
  return m;
}

}  // namespace

TEST_CASE("check_output_finite: Inf or NaN anywhere in the output is refused, finite floats pass", "[write][hostile]") {
  const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
  CHECK_NOTHROW(dtx::check_output_finite(one_accessor({0, 1, 2, 3, 4, 3.4e38f}), "o.glb"));
  CHECK_THROWS_WITH(dtx::check_output_finite(one_accessor({0, 1, 2, 3, inf, 5}), "o.glb"),
                    Catch::Contains("o.glb: accessor 0 'deltas' element 1") && Catch::Contains("32-bit float"));
  CHECK_THROWS_AS(dtx::check_output_finite(one_accessor({nan, 1, 2}), "o.glb"), dtx::InputError);
  // bounds and node transforms are doubles in JSON: they must fit a float too
  tinygltf::Model m = one_accessor({0, 1, 2});
  m.accessors[0].maxValues = {1e39, 0, 0};
  CHECK_THROWS_WITH(dtx::check_output_finite(m, "o.glb"), Catch::Contains("max"));
  m.accessors[0].maxValues.clear();
  tinygltf::Node n;
  n.translation = {3e38, 0, 0};
  m.nodes.push_back(n);
  CHECK_NOTHROW(dtx::check_output_finite(m, "o.glb"));
  m.nodes[0].translation = {1e39, 0, 0};
  CHECK_THROWS_WITH(dtx::check_output_finite(m, "o.glb"), Catch::Contains("node 0 translation"));
  // sparse values
  tinygltf::Model s = one_accessor({0, 1, 2, inf, 0, 0});
  s.accessors[0].bufferView = -1;
  s.accessors[0].count = 4;
  s.accessors[0].sparse.isSparse = true;
  s.accessors[0].sparse.count = 1;
  s.accessors[0].sparse.values.bufferView = 0;
  s.accessors[0].sparse.values.byteOffset = 12;
  CHECK_THROWS_WITH(dtx::check_output_finite(s, "o.glb"), Catch::Contains("sparse values"));
}

TEST_CASE("check_output_finite reads a buffer written to a scratch file as it was made", "[write][hostile]") {
  const float inf = std::numeric_limits<float>::infinity();
  for (bool finite : {true, false}) {
    const std::vector<float> values = {0, 1, 2, 3, finite ? 4.0f : inf, 5};
    tinygltf::Model m = one_accessor(values);
    dtx::detail::ScratchFile sink(".", "the test's buffer");
    sink.append(m.buffers[0].data.data(), m.buffers[0].data.size());
    m.buffers[0].data.clear();  // the bytes are in the scratch file only
    if (finite) CHECK_NOTHROW(dtx::check_output_finite(m, "o.glb", &sink));
    else CHECK_THROWS_WITH(dtx::check_output_finite(m, "o.glb", &sink), Catch::Contains("accessor 0 'deltas' element 1"));
  }
}

TEST_CASE("check_output_finite refuses the first non-finite float of a deferred accessor", "[write][hostile]") {
  tinygltf::Model m;
  m.buffers.resize(1);
  dtx::BufferBuilder bb(m);
  bb.defer();
  Eigen::MatrixX3d d = Eigen::MatrixX3d::Zero(4, 3);
  d(2, 1) = 1e39;  // finite as a double, not as a float
  const dtx::DeltaResult r = bb.add_delta(d, dtx::DeltaFormat{});
  CHECK(m.accessors.empty());  // kept as text, after the model's
  REQUIRE(bb.deferred_nonfinite());
  CHECK(bb.deferred_nonfinite()->accessor == r.accessor);
  CHECK(bb.deferred_nonfinite()->element == 2);
  CHECK_THROWS_WITH(dtx::check_output_finite(m, "o.glb", nullptr, &*bb.deferred_nonfinite()),
                    Catch::Contains("o.glb: accessor 0 element 2"));
  CHECK_THROWS_AS(bb.add_indices({0, 1, 2}), std::logic_error);  // the model is closed once deferring
}
