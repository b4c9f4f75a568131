#pragma once

#include <fstream>
#include <string>
#include <vector>

namespace alper {

// A CSV table with a header line. Cells may be quoted ("a, b"); errors name
// the file, the 1-based line and the column.
class CsvTable {
 public:
  // Reads `path`. A last line without its newline is a cut write: with
  // `drop_incomplete_last_line` it is dropped and reported by
  // dropped_last_line(); otherwise it is kept when it has all its cells.
  static CsvTable Read(const std::string& path, bool drop_incomplete_last_line = false);
  static CsvTable Parse(const std::string& text, const std::string& source,
                        bool drop_incomplete_last_line = false);

  const std::string& source() const { return source_; }
  const std::vector<std::string>& header() const { return header_; }
  size_t num_rows() const { return rows_.size(); }
  bool dropped_last_line() const { return dropped_last_line_; }

  // Index of a column; throws naming the file and the columns it has.
  int Column(const std::string& name) const;
  bool HasColumn(const std::string& name) const;
  // Throws unless the header starts with exactly these columns in this order.
  void RequireColumns(const std::vector<std::string>& names) const;

  const std::string& Cell(size_t row, int column) const;
  double GetDouble(size_t row, int column) const;  // finite or NaN/inf spelled out
  long long GetInt(size_t row, int column) const;
  // 1-based line number of a data row in the file.
  size_t LineOf(size_t row) const { return lines_[row]; }

 private:
  std::string source_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<size_t> lines_;
  bool dropped_last_line_ = false;
};

// Writes CSV rows, one flushed line at a time, so a killed writer leaves only
// whole lines behind (except possibly a cut last one, which CsvTable drops).
class CsvWriter {
 public:
  // Truncates (append = false) or appends; writes the header when the file is
  // new or empty.
  CsvWriter(const std::string& path, const std::vector<std::string>& header, bool append = false);
  void WriteRow(const std::vector<std::string>& cells);
  static std::string Quote(const std::string& cell);
  // Shortest decimal that reads back as the same double.
  static std::string Format(double value);

 private:
  std::string path_;
  size_t columns_;
  std::ofstream out_;
};

}  // namespace alper
