// The knitd pipeline on one page: every stage, the data passed between them,
// and where each is declared. Each stage is a pure function of its inputs; none
// does I/O (core/io/ reads and writes files at the edge).
//
//   Mesh ──► TimeField ──► KnitGraph ──► TracedYarn ──► Asm ══► Schedule ──► knitout::Program
//                                                           ║
//            design(mesh, DesignParams) -> Asm   (machine independent)
//            compile(Asm, MachineProfile) -> Program (per machine)
//
// Stages that exist today are declared below through their headers. The mesh,
// field, remesh, trace, asm and schedule stages are the subject of issues 3-5;
// each will add its header here with the same shape: typed input, Expected<>
// output, progress callback for the long ones.
#pragma once

#include "core/common/expected.hpp"           // Expected<T>, Error, Where
#include "core/knitout/diagnostics.hpp"       // Diagnostic, DiagKind
#include "core/knitout/machine_profile.hpp"   // MachineProfile
#include "core/knitout/parser.hpp"            // parse, write
#include "core/knitout/program.hpp"           // Program, Line, Needle
#include "core/knitout/simulator.hpp"         // simulate, Simulation, Statistics

namespace knitd {

// --- knitout: the machine-code end of the pipeline --------------------------
//
//   knitout::ParseResult  knitout::parse(std::string_view text);
//   std::string           knitout::write(const knitout::Program&);
//   knitout::Simulation   knitout::simulate(const knitout::Program&,
//                                           const knitout::MachineProfile&,
//                                           const knitout::SimulationOptions&);
//
// simulate() is the authority on whether a program is valid for a machine and
// what fabric it makes: its loop graph (Simulation::loops) is what the
// compiler's correctness proof compares with the traced yarn (issue 5).

}  // namespace knitd
