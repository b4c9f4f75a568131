#include "alper/localizers/common/landmarks.h"

#include <cmath>
#include <set>
#include <sstream>

#include "alper/core/csv.h"
#include "alper/core/error.h"
#include "alper/core/file_util.h"

namespace alper::loc {

std::vector<OrbitalLandmark> ReadLandmarks(const std::string& path) {
  const CsvTable t = CsvTable::Read(path);
  t.RequireColumns({"id", "x", "y", "sigma_m"});
  std::vector<OrbitalLandmark> out;
  std::set<long long> ids;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    OrbitalLandmark l;
    l.id = t.GetInt(r, 0);
    l.point_in_world = {t.GetDouble(r, 1), t.GetDouble(r, 2)};
    l.sigma_m = t.GetDouble(r, 3);
    const std::string where = path + ":" + std::to_string(t.LineOf(r));
    if (!l.point_in_world.allFinite()) throw Error(where + ": x, y must be finite");
    if (!(l.sigma_m > 0) || !std::isfinite(l.sigma_m))
      throw Error(where + ": sigma_m must be a positive number, got " + t.Cell(r, 3));
    if (!ids.insert(l.id).second) throw Error(where + ": duplicate id " + std::to_string(l.id));
    out.push_back(l);
  }
  return out;
}

void WriteLandmarks(const std::string& path, const std::vector<OrbitalLandmark>& landmarks) {
  std::ostringstream s;
  s << "id,x,y,sigma_m\n";
  for (const auto& l : landmarks)
    s << l.id << ',' << CsvWriter::Format(l.point_in_world.x()) << ','
      << CsvWriter::Format(l.point_in_world.y()) << ',' << CsvWriter::Format(l.sigma_m) << '\n';
  WriteFileAtomic(path, s.str());
}

}  // namespace alper::loc
