// knitctl edit: apply an edit script (core/asm/edit_script.hpp) to a stored
// stitch mesh; also converts between the JSON and .smobj formats.
#pragma once

#include <string>

namespace knitd::cli {

struct EditCommandOptions {
  std::string input;   // stitch mesh: .json (knitd-asm) or .smobj
  std::string script;  // knitd-edits JSON; empty = no edits (a conversion)
  std::string output;  // .json or .smobj by extension; empty = do not write
  std::string sf;      // smobj face library (.sf) for the output's faces; empty = do not write
  std::string faces;   // extra face library directory
  bool json = false;
};

int run_edit(const EditCommandOptions& opt);

}  // namespace knitd::cli
