#include "alper/core/csv.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "alper/core/error.h"
#include "alper/core/file_util.h"

namespace alper {
namespace {

std::vector<std::string> SplitLine(const std::string& line, const std::string& where) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"' && cell.empty()) {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
    } else {
      cell += c;
    }
  }
  if (quoted) throw Error(where + ": unterminated quoted cell");
  cells.push_back(cell);
  return cells;
}

}  // namespace

CsvTable CsvTable::Read(const std::string& path, bool drop_incomplete_last_line) {
  return Parse(ReadTextFile(path), path, drop_incomplete_last_line);
}

CsvTable CsvTable::Parse(const std::string& text, const std::string& source,
                         bool drop_incomplete_last_line) {
  CsvTable t;
  t.source_ = source;
  size_t pos = 0, line_no = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    const bool complete = end != std::string::npos;
    if (!complete) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::string where = source + ":" + std::to_string(line_no);
    if (t.header_.empty()) {
      t.header_ = SplitLine(line, where);
      continue;
    }
    if (!complete && drop_incomplete_last_line) {
      t.dropped_last_line_ = true;
      break;
    }
    auto cells = SplitLine(line, where);
    if (cells.size() != t.header_.size())
      throw Error(where + ": " + std::to_string(cells.size()) + " cells, expected " +
                  std::to_string(t.header_.size()) + " (one per column of the header)");
    t.rows_.push_back(std::move(cells));
    t.lines_.push_back(line_no);
  }
  if (t.header_.empty()) throw Error(source + ": empty CSV file (no header line)");
  return t;
}

bool CsvTable::HasColumn(const std::string& name) const {
  for (const auto& h : header_)
    if (h == name) return true;
  return false;
}

int CsvTable::Column(const std::string& name) const {
  for (size_t i = 0; i < header_.size(); ++i)
    if (header_[i] == name) return static_cast<int>(i);
  std::string have;
  for (const auto& h : header_) have += (have.empty() ? "" : ",") + h;
  throw Error(source_ + ": missing column '" + name + "' (header: " + have + ")");
}

void CsvTable::RequireColumns(const std::vector<std::string>& names) const {
  for (size_t i = 0; i < names.size(); ++i) {
    if (i >= header_.size() || header_[i] != names[i]) {
      std::string want, have;
      for (const auto& n : names) want += (want.empty() ? "" : ",") + n;
      for (const auto& h : header_) have += (have.empty() ? "" : ",") + h;
      throw Error(source_ + ":1: expected columns " + want + ", got " + have);
    }
  }
}

const std::string& CsvTable::Cell(size_t row, int column) const {
  return rows_.at(row).at(static_cast<size_t>(column));
}

double CsvTable::GetDouble(size_t row, int column) const {
  const std::string& s = Cell(row, column);
  const char* begin = s.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  // Decimal numbers, or the "nan", "inf", "-inf" CsvWriter::Format writes:
  // strtod also takes hexadecimal ("0x1p3"), which no writer produces.
  const bool decimal = s.find_first_not_of("0123456789+-.eE") == std::string::npos || s == "nan" ||
                       s == "inf" || s == "-inf";
  if (s.empty() || !decimal || end != begin + s.size() || errno == ERANGE)
    throw Error(source_ + ":" + std::to_string(lines_[row]) + ": column '" + header_[column] +
                "': '" + s + "' is not a number");
  return v;
}

long long CsvTable::GetInt(size_t row, int column) const {
  const std::string& s = Cell(row, column);
  long long v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || ptr != s.data() + s.size())
    throw Error(source_ + ":" + std::to_string(lines_[row]) + ": column '" + header_[column] +
                "': '" + s + "' is not an integer");
  return v;
}

CsvWriter::CsvWriter(const std::string& path, const std::vector<std::string>& header, bool append)
    : path_(path), columns_(header.size()) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::error_code ec;
  const bool had_content = append && std::filesystem::exists(p, ec) &&
                           std::filesystem::file_size(p, ec) > 0;
  out_.open(path, append ? std::ios::app : std::ios::trunc);
  if (!out_) throw Error(path + ": cannot open for writing: " + std::strerror(errno));
  if (!had_content) WriteRow(header);
}

std::string CsvWriter::Quote(const std::string& cell) {
  if (cell.find_first_of(",\"\n") == std::string::npos) return cell;
  std::string q = "\"";
  for (char c : cell) {
    if (c == '\n') c = ' ';
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

std::string CsvWriter::Format(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, ptr);
}

void CsvWriter::WriteRow(const std::vector<std::string>& cells) {
  if (cells.size() != columns_)
    throw Error(path_ + ": row of " + std::to_string(cells.size()) + " cells, expected " +
                std::to_string(columns_));
  std::string line;
  for (size_t i = 0; i < cells.size(); ++i) line += (i ? "," : "") + Quote(cells[i]);
  line += '\n';
  out_ << line;
  out_.flush();
  if (!out_) throw Error(path_ + ": write failed: " + std::strerror(errno));
}

}  // namespace alper
