#include "alper/localizers/tpt/tie_points.h"

#include <cmath>
#include <set>
#include <sstream>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"

namespace alper::tpt {

int TiePointSet::NumTiePoints() const {
  int n = 0;
  for (const auto& p : points) n += p.has_feature ? 1 : 0;
  return n;
}

int TiePointSet::NumOrbitalOnly() const { return static_cast<int>(points.size()) - NumTiePoints(); }

int TiePointSet::Frame() const {
  for (const auto& p : points)
    if (p.has_feature) return p.frame;
  return -1;
}

TiePointSet ReadTiePoints(const std::string& path) {
  const CsvTable t = CsvTable::Read(path);
  t.RequireColumns({"id", "kind", "x", "y", "sigma_m", "frame", "u", "v", "sigma_px"});
  TiePointSet set;
  std::set<long long> ids;
  int frame = -1;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    const std::string where = path + ":" + std::to_string(t.LineOf(r));
    TiePoint p;
    p.id = t.GetInt(r, 0);
    const std::string& kind = t.Cell(r, 1);
    if (kind != "tie" && kind != "orbital")
      throw Error(where + ": column 'kind' is '" + kind + "', expected 'tie' or 'orbital'");
    p.has_feature = kind == "tie";
    p.point_in_world = {t.GetDouble(r, 2), t.GetDouble(r, 3)};
    p.sigma_m = t.GetDouble(r, 4);
    if (!p.point_in_world.allFinite()) throw Error(where + ": x, y must be finite");
    if (!(p.sigma_m > 0) || !std::isfinite(p.sigma_m))
      throw Error(where + ": sigma_m must be a positive number, got '" + t.Cell(r, 4) + "'");
    if (p.has_feature) {
      p.frame = static_cast<int>(t.GetInt(r, 5));
      p.pixel = {t.GetDouble(r, 6), t.GetDouble(r, 7)};
      p.sigma_px = t.GetDouble(r, 8);
      if (p.frame < 0) throw Error(where + ": frame must be >= 0, got " + t.Cell(r, 5));
      if (!p.pixel.allFinite()) throw Error(where + ": u, v must be finite for a tie-point");
      if (!(p.sigma_px > 0) || !std::isfinite(p.sigma_px))
        throw Error(where + ": sigma_px must be a positive number, got '" + t.Cell(r, 8) + "'");
      if (frame >= 0 && p.frame != frame)
        throw Error(where + ": tie-point of frame " + std::to_string(p.frame) +
                    ", but earlier ones are of frame " + std::to_string(frame) +
                    " (all tie-points are picked in one image)");
      frame = p.frame;
    } else {
      for (int c = 5; c <= 8; ++c)
        if (!t.Cell(r, c).empty())
          throw Error(where + ": column '" + t.header()[c] +
                      "' must be empty for an 'orbital' landmark, got '" + t.Cell(r, c) + "'");
    }
    if (!ids.insert(p.id).second) throw Error(where + ": duplicate id " + std::to_string(p.id));
    set.points.push_back(p);
  }
  return set;
}

void WriteTiePoints(const std::string& path, const TiePointSet& set) {
  std::ostringstream s;
  s << "id,kind,x,y,sigma_m,frame,u,v,sigma_px\n";
  for (const auto& p : set.points) {
    s << p.id << ',' << (p.has_feature ? "tie" : "orbital") << ','
      << CsvWriter::Format(p.point_in_world.x()) << ',' << CsvWriter::Format(p.point_in_world.y())
      << ',' << CsvWriter::Format(p.sigma_m) << ',';
    if (p.has_feature)
      s << p.frame << ',' << CsvWriter::Format(p.pixel.x()) << ','
        << CsvWriter::Format(p.pixel.y()) << ',' << CsvWriter::Format(p.sigma_px);
    else
      s << ",,,";
    s << '\n';
  }
  WriteFileAtomic(path, s.str());
}

}  // namespace alper::tpt
