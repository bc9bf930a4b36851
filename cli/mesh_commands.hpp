// knitctl's local mesh commands: remesh (mesh to knit graph).
#pragma once

#include <optional>
#include <string>

namespace knitd::cli {

struct RemeshCommandOptions {
  std::string mesh;
  std::string output;  // knit graph JSON; empty = do not write
  std::string traced;  // traced yarn as autoknit .st; empty = do not write
  std::optional<double> size_mm, scale;
  double stitch_width = 3.66, stitch_height = 1.73;
  std::string constraints;  // .json or .cons
  std::string axis = "y";
  std::string closed = "fiedler";  // or "axis"
  bool json = false;
};

int run_remesh(const RemeshCommandOptions& opt);

}  // namespace knitd::cli
