// knitctl preview: the pictures of a job, written to a folder.
#pragma once

#include <string>

namespace knitd::cli {

struct PreviewCommandOptions {
  std::string asm_in;   // stitch mesh JSON (required)
  std::string program;  // knitout program; empty = no timeline
  std::string machine;  // profile name or JSON; empty = from ;;Machine:, else "ideal"
  std::string out_dir;  // DIR: pattern.svg, pattern.png, timeline.svg, yarn.glb
  std::string faces;    // extra face library directory
  bool tubes = false;   // yarn.glb as tubes instead of lines
  bool json = false;
};

// Writes DIR/pattern.svg, DIR/pattern.png, DIR/yarn.glb and, with a program,
// DIR/timeline.svg. Exit 0 written, 1 invalid input, 2 unreadable/unwritable.
int run_preview(const PreviewCommandOptions& opt);

}  // namespace knitd::cli
