// Reading and writing knitout text.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"
#include "core/knitout/diagnostics.hpp"
#include "core/knitout/program.hpp"

namespace knitd::knitout {

struct ParseResult {
  Program program;                       // every line that parsed; bad lines are left out
  std::vector<Diagnostic> diagnostics;   // errors and warnings, in line order
  bool ok() const { return count_errors(diagnostics) == 0; }
};

// Parses knitout text (any version; the whole specification plus the
// x-stitch-number, x-speed-number, x-presser-mode and x-sub-roller-number
// extensions; other x-* opcodes and X-* headers are kept with a warning).
// Never fails as a whole: each rejected line gives an error diagnostic with its
// line and column, and parsing goes on with the next line.
ParseResult parse(std::string_view text);

// parse(), but the first error becomes the Error ("file:line:col: message").
Expected<Program> parse_program(std::string_view text, std::string_view file_name = {});

// Writes a program as standard knitout text (LF line endings, single spaces).
// parse(write(p)).program == p for every p that parse() produced without errors.
std::string write(const Program& program);

}  // namespace knitd::knitout
