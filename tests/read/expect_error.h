#pragma once
// Test helper: asserts an exception type and a message substring.

#include <catch2/catch.hpp>

#include <functional>
#include <string>

namespace dtx_test {

template <class E>
void require_throws_with(const std::function<void()>& f, const std::string& substring) {
  try {
    f();
  } catch (const E& e) {
    INFO("message: " << e.what());
    CHECK(std::string(e.what()).find(substring) != std::string::npos);
    return;
  } catch (const std::exception& e) {
    FAIL("wrong exception type, message: " << e.what());
  }
  FAIL("expected an exception with '" << substring << "'");
}

}  // namespace dtx_test
