#include <CLI/CLI.hpp>

#include <iostream>

#include "dtx/version.h"

int main(int argc, char** argv) {
  CLI::App app{"dtx: deformation transfer for triangle meshes"};
  app.set_version_flag("--version", std::string("dtx ") + dtx::version());
  CLI11_PARSE(app, argc, argv);
  return 0;
}
