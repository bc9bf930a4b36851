// The needle-bed timeline of a knitout program (see preview.hpp).
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "core/knitout/simulator.hpp"
#include "preview/canvas.hpp"
#include "preview/preview.hpp"

namespace knitd::preview {

namespace {

using knitout::Bed;
using knitout::Direction;
using knitout::Line;
using knitout::Needle;
using knitout::OpCode;

enum class RowKind { Knit, Transfer, Drop, Rack };

struct Row {
  RowKind kind = RowKind::Knit;
  Direction dir = Direction::None;
  std::uint32_t first_line = 0;
  double racking = 0;
};

// One operation's place in the picture.
struct Mark {
  std::size_t line = 0;  // index into program.lines
  int row = -1;          // -1: a gutter mark between rows
  int gutter_slot = 0;   // position within a run of gutter marks
  int gutter_row = 0;    // the row it precedes
};

// Groups operations into rows by the simulator's carriage pass model
// (core/knitout/simulator.hpp), which it mirrors; the test checks the row
// count against the simulator's pass count.
class PassGrouper {
 public:
  // The row of a needle operation, starting a new one when the pass changes.
  int needle_op(const knitout::Program& prog, const Line& l, std::vector<Row>& rows) {
    auto cs = prog.carriers(l);
    switch (l.op) {
      case OpCode::Knit:
      case OpCode::Tuck:
        if (cs.empty()) return drop(l.needle, rows, l);
        return knit(l, cs, rows);
      case OpCode::Miss: return knit(l, cs, rows);
      case OpCode::Split:
        if (cs.empty()) return transfer(l.needle, rows, l);
        return knit(l, cs, rows);
      case OpCode::Xfer: return transfer(l.needle, rows, l);
      case OpCode::Drop:
      case OpCode::Amiss: return drop(l.needle, rows, l);
      default: return -1;
    }
  }
  int rack(const Line& l, std::vector<Row>& rows) {
    end();
    racking_ = l.value;
    rows.push_back({RowKind::Rack, Direction::None, l.line_number, racking_});
    return static_cast<int>(rows.size() - 1);
  }
  void end() { kind_ = None; }

 private:
  enum Kind { None, Knit, Transfer, Drop };
  double position(Needle n) const { return knitout::is_front_side(n.bed) ? n.index : n.index + racking_; }
  bool used(Needle n) const {
    auto it = stamp_.find(key(n));
    return it != stamp_.end() && it->second == pass_;
  }
  void touch(Needle n) { stamp_[key(n)] = pass_; }
  static std::int64_t key(Needle n) { return static_cast<std::int64_t>(n.index) * 4 + static_cast<int>(n.bed); }
  void start(Kind k, std::vector<Row>& rows, const Line& l, RowKind rk) {
    kind_ = k;
    ++pass_;
    rows.push_back({rk, l.dir, l.line_number, racking_});
  }
  int knit(const Line& l, std::span<const knitout::CarrierId> cs, std::vector<Row>& rows) {
    const double p = position(l.needle);
    const bool same = kind_ == Knit && dir_ == l.dir && !used(l.needle) &&
                      std::equal(cs.begin(), cs.end(), carriers_.begin(), carriers_.end()) &&
                      (l.dir == Direction::Plus ? p >= last_ : p <= last_);
    if (!same) {
      start(Knit, rows, l, RowKind::Knit);
      dir_ = l.dir;
      carriers_.assign(cs.begin(), cs.end());
    }
    last_ = p;
    touch(l.needle);
    return static_cast<int>(rows.size() - 1);
  }
  int transfer(Needle from, std::vector<Row>& rows, const Line& l) {
    const bool front = knitout::is_front_side(from.bed);
    if (!(kind_ == Transfer && from_front_ == front && !used(from))) {
      start(Transfer, rows, l, RowKind::Transfer);
      rows.back().dir = Direction::None;
      from_front_ = front;
    }
    touch(from);
    return static_cast<int>(rows.size() - 1);
  }
  int drop(Needle n, std::vector<Row>& rows, const Line& l) {
    if (!(kind_ == Drop && !used(n))) {
      start(Drop, rows, l, RowKind::Drop);
      rows.back().dir = Direction::None;
    }
    touch(n);
    return static_cast<int>(rows.size() - 1);
  }

  Kind kind_ = None;
  std::uint32_t pass_ = 0;
  std::map<std::int64_t, std::uint32_t> stamp_;
  Direction dir_ = Direction::None;
  std::vector<knitout::CarrierId> carriers_;
  double last_ = 0;
  double racking_ = 0;
  bool from_front_ = true;
};

Rgb op_colour(OpCode op) {
  switch (op) {
    case OpCode::Knit: return hex_rgb(0x2b6cb0);
    case OpCode::Tuck: return hex_rgb(0xf08c00);
    case OpCode::Split: return hex_rgb(0x8e44ad);
    case OpCode::Xfer: return hex_rgb(0x2f9e44);
    case OpCode::Drop: return hex_rgb(0xe03131);
    case OpCode::Amiss: return hex_rgb(0x8b1a1a);
    case OpCode::Miss: return hex_rgb(0xadb5bd);
    case OpCode::Rack: return hex_rgb(0x111111);
    case OpCode::In:
    case OpCode::Inhook: return hex_rgb(0x0ca678);
    case OpCode::Out:
    case OpCode::Outhook: return hex_rgb(0xc2255c);
    case OpCode::Releasehook: return hex_rgb(0x1098ad);
    default: return hex_rgb(0x868e96);
  }
}

std::string op_name(const knitout::Program&, const Line& l) {
  if (l.op == OpCode::XOther) return "x-other";
  return std::string(knitout::opcode_name(l.op));
}

// "knit + f12 3" for a title.
std::string describe(const knitout::Program& p, const Line& l) {
  std::string s = op_name(p, l);
  if (l.op == OpCode::XOther) s = std::string(p.extension(l));
  switch (l.op) {
    case OpCode::Knit:
    case OpCode::Tuck:
    case OpCode::Miss:
    case OpCode::Split: s += std::string(" ") + knitout::to_char(l.dir); break;
    default: break;
  }
  switch (l.op) {
    case OpCode::Knit:
    case OpCode::Tuck:
    case OpCode::Miss:
    case OpCode::Drop:
    case OpCode::Amiss: s += " " + knitout::to_string(l.needle); break;
    case OpCode::Split:
    case OpCode::Xfer: s += " " + knitout::to_string(l.needle) + " " + knitout::to_string(l.needle2); break;
    case OpCode::Rack: s += " " + fmt_num(l.value, 2); break;
    case OpCode::Stitch: s += " " + fmt_num(l.value, 2) + " " + fmt_num(l.value2, 2); break;
    case OpCode::XStitchNumber:
    case OpCode::XSpeedNumber:
    case OpCode::XSubRollerNumber: s += " " + fmt_num(l.value, 0); break;
    case OpCode::XPresserMode: s += " " + std::string(knitout::to_string(l.presser)); break;
    default: break;
  }
  for (auto c : p.carriers(l)) s += " " + std::string(p.carrier_name(c));
  if (l.line_number) s = "line " + std::to_string(l.line_number) + ": " + s;
  return s;
}

bool is_needle_op(OpCode op) {
  switch (op) {
    case OpCode::Knit:
    case OpCode::Tuck:
    case OpCode::Miss:
    case OpCode::Split:
    case OpCode::Xfer:
    case OpCode::Drop:
    case OpCode::Amiss: return true;
    default: return false;
  }
}

}  // namespace

Expected<TimelineViews> render_timeline(const knitout::Program& program, const knitout::MachineProfile& profile,
                                        const TimelineOptions& opt) {
  if (!(opt.needle_px > 0 && opt.needle_px <= 200 && opt.row_px > 0 && opt.row_px <= 200 && opt.max_height_px > 0))
    return make_error(ErrorCode::InvalidArgument, "timeline preview: needle_px and row_px must be in (0, 200]");
  knitout::SimulationOptions so;
  so.track_history = false;
  const knitout::Simulation sim = knitout::simulate(program, profile, so);
  if (!sim.ok() && !opt.allow_errors) {
    for (const auto& d : sim.diagnostics) {
      if (d.severity != knitout::Severity::Error) continue;
      Where w;
      w.line = d.line;
      w.column = d.column;
      return make_error(ErrorCode::InvalidArgument,
                        "the program has " + std::to_string(sim.error_count()) + " error(s) on machine " +
                            profile.name + "; the first: " + d.message + " [" + std::string(knitout::kind_name(d.kind)) +
                            "]",
                        w);
    }
  }
  const auto& st = sim.stats;
  if (st.operations == 0) return make_error(ErrorCode::InvalidArgument, "the program has no operations to draw");

  // Layout pass 1: rows and marks.
  std::vector<Row> rows;
  std::vector<Mark> marks;
  PassGrouper grouper;
  std::int32_t lo = std::numeric_limits<std::int32_t>::max(), hi = std::numeric_limits<std::int32_t>::min();
  int gutter_run = 0;
  for (std::size_t i = 0; i < program.lines.size(); ++i) {
    const Line& l = program.lines[i];
    if (l.op == OpCode::None) continue;
    Mark m;
    m.line = i;
    if (is_needle_op(l.op)) {
      m.row = grouper.needle_op(program, l, rows);
      lo = std::min(lo, l.needle.index), hi = std::max(hi, l.needle.index);
      if (l.op == OpCode::Xfer || l.op == OpCode::Split)
        lo = std::min(lo, l.needle2.index), hi = std::max(hi, l.needle2.index);
      gutter_run = 0;
    } else if (l.op == OpCode::Rack) {
      m.row = grouper.rack(l, rows);
      gutter_run = 0;
    } else {
      grouper.end();
      m.gutter_row = static_cast<int>(rows.size());
      m.gutter_slot = gutter_run++;
    }
    marks.push_back(m);
  }
  if (lo > hi) lo = hi = 0;
  const int needles = hi - lo + 1;

  // Geometry.
  const double npx = opt.needle_px;
  const double header = 150, gutter = 150, gap = 28, right = 40, bottom = 30;
  const double bed_w = npx * needles;
  const bool side = opt.layout == BedLayout::SideBySide;
  const double beds_w = side ? 2 * bed_w + gap : 2 * bed_w;
  const double width = std::max(gutter + beds_w + right, 980.0);
  // Rack rows are half height; shrink rows to fit the height limit, to 1 px at least.
  double units = 0;
  for (const auto& r : rows) units += r.kind == RowKind::Rack ? 0.5 : 1.0;
  double row_h = opt.row_px;
  if (units * row_h > opt.max_height_px) row_h = std::max(1.0, opt.max_height_px / std::max(units, 1.0));
  std::vector<double> row_y(rows.size() + 1, header);
  for (std::size_t r = 0; r < rows.size(); ++r)
    row_y[r + 1] = row_y[r] + (rows[r].kind == RowKind::Rack ? 0.5 : 1.0) * row_h;
  const double height = row_y.back() + bottom;

  auto column_x = [&](Needle n) {
    const double i = n.index - lo;
    const bool back = !knitout::is_front_side(n.bed);
    if (side) return gutter + (back ? bed_w + gap : 0) + i * npx;
    return gutter + (2 * i + (back ? 1 : 0)) * npx;
  };

  // Title and summary strip (the simulator's numbers).
  std::string summary = std::to_string(st.passes) + " passes (" + std::to_string(st.knit_passes) + " knit, " +
                        std::to_string(st.transfer_passes) + " transfer, " + std::to_string(st.drop_passes) +
                        " drop) \u00b7 " + std::to_string(st.transfers) + " transfers \u00b7 " +
                        std::to_string(st.racks) + " racks (max " + fmt_num(st.max_racking, 2) + ") \u00b7 " +
                        std::to_string(st.operations) + " operations, " + std::to_string(st.lines) + " lines";
  if (st.any_needle)
    summary += " \u00b7 needles " + std::to_string(st.min_needle) + ".." + std::to_string(st.max_needle);
  summary += " \u00b7 ~" + fmt_num(st.machine_seconds, 0) + " s \u00b7 " + fmt_num(st.yarn_mm / 1000.0, 2) + " m yarn";
  if (!sim.ok()) summary += " \u00b7 " + std::to_string(sim.error_count()) + " ERRORS";

  auto draw = [&](Canvas& cv) {
  const Rgb ink = hex_rgb(0x222222), grey = hex_rgb(0x666666);
  cv.text(12, 22, 15, "needle-bed timeline", ink, Anchor::Start, true);
  cv.text(190, 22, 11, "machine " + profile.name + "; time runs down, one row per carriage pass", grey);
  cv.rect(10, 32, width - 20, 26, Style{hex_rgb(0xf1f3f5), 1, hex_rgb(0xced4da), 0.5});
  cv.text(18, 49, 12, summary, ink);

  // Legend.
  const OpCode legend_ops[] = {OpCode::Knit, OpCode::Tuck, OpCode::Split, OpCode::Xfer, OpCode::Drop,
                               OpCode::Amiss, OpCode::Miss, OpCode::Rack,  OpCode::In,   OpCode::Out};
  double lx = 12;
  for (OpCode op : legend_ops) {
    cv.rect(lx, 68, 12, 12, Style{op_colour(op), 1, std::nullopt, 1});
    std::string name(knitout::opcode_name(op));
    if (op == OpCode::In) name = "in/inhook";
    if (op == OpCode::Out) name = "out/outhook";
    cv.text(lx + 16, 78, 11, name, ink);
    lx += 30 + 6.5 * static_cast<double>(name.size());
  }
  cv.text(lx + 8, 78, 11, "rows tinted by pass kind: knit, transfer, drop", grey);

  // Bed headings and needle ticks.
  const double ty = header - 12;
  if (side) {
    cv.text(gutter + bed_w / 2, header - 34, 12, "front bed", ink, Anchor::Middle, true);
    cv.text(gutter + bed_w + gap + bed_w / 2, header - 34, 12, "back bed", ink, Anchor::Middle, true);
  } else {
    cv.text(gutter + beds_w / 2, header - 34, 12, "front and back bed interleaved (f, b per needle)", ink,
            Anchor::Middle, true);
  }
  cv.text(12, header - 34, 11, "carriers, settings", grey);
  const int tick = needles <= 40 ? 5 : needles <= 200 ? 10 : needles <= 600 ? 50 : 100;
  for (int i = lo; i <= hi; ++i) {
    // Every tick-th needle, and the ends when they are not too close to a tick.
    const bool end = (i == lo || i == hi) && std::abs(i % tick) > tick / 4 && std::abs(i % tick) < tick - tick / 4;
    if (i % tick != 0 && !end) continue;
    for (Bed b : {Bed::Front, Bed::Back}) {
      if (side || b == Bed::Front) {
        double x = column_x({b, i}) + (side ? npx / 2 : npx);
        cv.text(x, ty, 9, std::to_string(i), grey, Anchor::Middle);
      }
    }
  }

  // Row backgrounds and pass arrows.
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const Row& row = rows[r];
    const double y = row_y[r], h = row_y[r + 1] - row_y[r];
    if (cv.collecting()) {
      static const char* const kRowKind[] = {"row knit", "row transfer", "row drop", "row rack"};
      cv.mark(kRowKind[static_cast<int>(row.kind)], "line " + std::to_string(row.first_line), gutter, y,
              gutter + beds_w, y + h);
    }
    if (row.kind == RowKind::Rack) continue;
    Rgb tint = row.kind == RowKind::Knit ? hex_rgb(0xeef3fb) : row.kind == RowKind::Transfer ? hex_rgb(0xecf8ee)
                                                                                              : hex_rgb(0xfbeeee);
    if (side) {
      cv.rect(gutter, y, bed_w, h, Style{tint, 1, std::nullopt, 1});
      cv.rect(gutter + bed_w + gap, y, bed_w, h, Style{tint, 1, std::nullopt, 1});
    } else {
      cv.rect(gutter, y, beds_w, h, Style{tint, 1, std::nullopt, 1});
    }
    if (row.kind == RowKind::Knit && h >= 3) {
      // A small arrow in the gutter pointing the carriage direction.
      const double ax = gutter - 14, cy = y + h / 2, a = std::min(4.0, h / 2);
      std::vector<Pt> tri = row.dir == Direction::Minus
                                ? std::vector<Pt>{{ax + a, cy - a}, {ax + a, cy + a}, {ax - a, cy}}
                                : std::vector<Pt>{{ax - a, cy - a}, {ax - a, cy + a}, {ax + a, cy}};
      cv.polygon(tri, Style{hex_rgb(0x495057), 1, std::nullopt, 1});
    }
  }
  if (side) {
    cv.rect(gutter, header, bed_w, row_y.back() - header, Style{std::nullopt, 1, hex_rgb(0xadb5bd), 0.5});
    cv.rect(gutter + bed_w + gap, header, bed_w, row_y.back() - header,
            Style{std::nullopt, 1, hex_rgb(0xadb5bd), 0.5});
  } else {
    cv.rect(gutter, header, beds_w, row_y.back() - header, Style{std::nullopt, 1, hex_rgb(0xadb5bd), 0.5});
  }

  // Operations, one mark each.
  const double gap_px = row_h >= 4 ? 1 : 0;
  for (const Mark& m : marks) {
    const Line& l = program.lines[m.line];
    const Rgb col = op_colour(l.op);
    auto note = [&](double x0, double y0, double x1, double y1) {
      if (cv.collecting()) cv.mark("op op-" + op_name(program, l), describe(program, l), x0, y0, x1, y1);
    };
    if (m.row < 0) {
      // Gutter: small squares left to right at the boundary before its row.
      const double y = row_y[std::min<std::size_t>(m.gutter_row, rows.size())];
      const double x = 10 + 7.0 * (m.gutter_slot % 16);
      cv.rect(x, y - 2.5, 5, 5, Style{col, 1, std::nullopt, 1});
      note(x, y - 2.5, x + 5, y + 2.5);
      continue;
    }
    const double y = row_y[m.row], h = row_y[m.row + 1] - row_y[m.row];
    if (l.op == OpCode::Rack) {
      const double cy = y + h / 2;
      cv.line({gutter, cy}, {gutter + beds_w, cy}, col, std::max(0.5, h / 3), 1, 6);
      if (h >= 3) cv.text(gutter - 4, cy + 3, 9, "rack " + fmt_num(l.value, 2), col, Anchor::End);
      note(gutter, y, gutter + beds_w, y + h);
      continue;
    }
    const double x = column_x(l.needle);
    const bool slider = knitout::is_slider(l.needle.bed);
    const double mh = l.op == OpCode::Miss ? std::max(0.5, (h - gap_px) / 2) : std::max(0.5, h - gap_px);
    const double my = y + (h - gap_px - mh) / 2;
    Style s{col, 1, std::nullopt, 1};
    if (slider) s = Style{std::nullopt, 1, col, std::min(1.0, mh / 2)};
    if (l.op == OpCode::Xfer || l.op == OpCode::Split) {
      // A block at the source and a line to the target needle.
      const double tx = column_x(l.needle2) + npx / 2;
      cv.rect(x + 0.5, my, npx - 1, mh, s);
      cv.line({x + npx / 2, my + mh / 2}, {tx, my + mh / 2}, col, std::min(1.0, mh / 2), 0.7);
      note(std::min(x + 0.5, tx), my, std::max(x + npx - 0.5, tx), my + mh);
      continue;
    }
    cv.rect(x + 0.5, my, npx - 1, mh, s);
    note(x + 0.5, my, x + npx - 0.5, my + mh);
  }
  };

  TimelineViews out;
  out.width = width;
  out.height = height;
  out.summary = summary;
  for (SurfaceKind kind : {SurfaceKind::Svg, SurfaceKind::Png}) {
    if (kind == SurfaceKind::Png && !opt.png) continue;
    if (kind == SurfaceKind::Png && width * height > 4e7)
      return make_error(ErrorCode::InvalidArgument, "timeline preview: " + fmt_num(width, 0) + " x " +
                                                        fmt_num(height, 0) + " px is too large for a PNG");
    Canvas cv(kind, width, height);
    if (kind == SurfaceKind::Svg) cv.collect_marks(&out.marks);
    draw(cv);
    auto bytes = cv.finish();
    if (!bytes) return bytes.error();
    (kind == SurfaceKind::Svg ? out.svg : out.png) = std::move(*bytes);
  }
  return out;
}

}  // namespace knitd::preview
