#include "core/ply_io.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>

#include "core/cancel.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/huge_pages.h"
#include "core/parallel.h"

namespace geoalign {

bool PlyWriteOptions::IsValid(std::string*) const { return true; }

namespace {

// ---------------------------------------------------------------------------
// Header model.

constexpr bool kHostLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;
// Row-by-row elements (ASCII, lists) look at the cancel flag every 65536 rows.
constexpr int64_t kInterruptCheckRowMask = (1 << 16) - 1;

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };
enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

int TypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

bool IsFloatType(PlyType t) { return t == PlyType::kFloat32 || t == PlyType::kFloat64; }

bool ParseType(const std::string& s, PlyType* t) {
  if (s == "char" || s == "int8")
    *t = PlyType::kInt8;
  else if (s == "uchar" || s == "uint8")
    *t = PlyType::kUint8;
  else if (s == "short" || s == "int16")
    *t = PlyType::kInt16;
  else if (s == "ushort" || s == "uint16")
    *t = PlyType::kUint16;
  else if (s == "int" || s == "int32")
    *t = PlyType::kInt32;
  else if (s == "uint" || s == "uint32")
    *t = PlyType::kUint32;
  else if (s == "float" || s == "float32")
    *t = PlyType::kFloat32;
  else if (s == "double" || s == "float64")
    *t = PlyType::kFloat64;
  else
    return false;
  return true;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;

  int Find(const std::string& n) const {
    for (size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == n) return static_cast<int>(i);
    }
    return -1;
  }
  bool AllScalar() const {
    for (const auto& p : properties) {
      if (p.is_list) return false;
    }
    return true;
  }
  size_t Stride() const {  // scalar elements only
    size_t s = 0;
    for (const auto& p : properties) s += TypeSize(p.type);
    return s;
  }
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kBinaryLittleEndian;
  std::vector<PlyElement> elements;
  std::vector<std::string> comments;  // without "comment " and without the offset line
  bool has_offset = false;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();

  const PlyElement* Find(const std::string& name) const {
    for (const auto& e : elements) {
      if (e.name == name) return &e;
    }
    return nullptr;
  }
};

std::vector<std::string> SplitWords(const std::string& line) {
  std::vector<std::string> words;
  std::istringstream ss(line);
  std::string w;
  while (ss >> w) words.push_back(w);
  return words;
}

// ---------------------------------------------------------------------------
// Reader: header parsing, then the elements in file order.

class PlyReader {
 public:
  explicit PlyReader(const std::string& path) : path_(path) {
    file_ = std::fopen(path.c_str(), "rb");
    if (!file_) throw BadInput(path, std::string("cannot read file: ") + std::strerror(errno));
    buffer_.resize(1 << 20);
    ParseHeader();
    CheckCountsFitTheFile();
  }
  ~PlyReader() {
    if (file_) std::fclose(file_);
  }
  PlyReader(const PlyReader&) = delete;
  PlyReader& operator=(const PlyReader&) = delete;

  const PlyHeader& header() const { return header_; }
  [[noreturn]] void Fail(const std::string& problem) const { throw BadInput(path_, problem); }

  // Visits every row of every element in file order. For each row of an
  // element, `fn(element_index, row, scalars, lists)` gets one double per
  // property (NaN placeholder for list properties) and, for list properties,
  // their items in `lists[property_index]`.
  using RowFn = std::function<void(int element_index, int64_t row, const double* scalars,
                                   const std::vector<std::vector<double>>& lists)>;
  void ReadAll(const std::vector<bool>& wanted, const RowFn& fn) {
    for (size_t e = 0; e < header_.elements.size(); ++e) {
      ReadElement(static_cast<int>(e), wanted[e], fn, nullptr);
    }
    CheckEnd();
  }

  // The bulk path of binary files: element `element_index` (binary, scalar
  // properties only: CanReadInBlocks) is read in blocks of whole rows straight
  // from the file, `fn(rows, row0, n)` picking its properties by byte offset
  // (PropertyOffset, DecodeAt) instead of one decoded double per property and
  // a call per row; the other elements are skipped as ReadAll skips them.
  using BlockFn = std::function<void(const char* rows, int64_t row0, int64_t n)>;
  bool CanReadInBlocks(int element_index) const {
    return header_.format != PlyFormat::kAscii && header_.elements[element_index].AllScalar();
  }
  void ReadAllInBlocks(int element_index, const BlockFn& fn) {
    for (size_t e = 0; e < header_.elements.size(); ++e) {
      const bool mine = static_cast<int>(e) == element_index;
      ReadElement(static_cast<int>(e), false, nullptr, mine ? &fn : nullptr);
    }
    CheckEnd();
  }
  static size_t PropertyOffset(const PlyElement& e, int k) {
    size_t off = 0;
    for (int i = 0; i < k; ++i) off += TypeSize(e.properties[i].type);
    return off;
  }
  // Property `k` of element `e` in a row's bytes (ReadAllInBlocks).
  double DecodeAt(const char* row, size_t offset, PlyType t) const {
    if (t == PlyType::kFloat32 && header_.format == PlyFormat::kBinaryLittleEndian &&
        kHostLittleEndian) {  // what splatting writes: no byte swap, no switch
      float v;
      std::memcpy(&v, row + offset, 4);
      return v;
    }
    return Decode(row + offset, t);
  }

 private:
  // ---- raw input
  bool Fill() {
    if (eof_) return false;
    begin_ = 0;
    end_ = std::fread(buffer_.data(), 1, buffer_.size(), file_);
    if (end_ == 0) {
      if (std::ferror(file_)) Fail(std::string("read error: ") + std::strerror(errno));
      eof_ = true;
      return false;
    }
    return true;
  }
  bool ReadBytes(char* dst, size_t n) {
    while (n > 0) {
      if (begin_ == end_ && n >= buffer_.size() && !eof_) {
        // A large read goes straight into its destination, past the buffer.
        const size_t k = std::fread(dst, 1, n, file_);
        if (k < n && std::ferror(file_)) Fail(std::string("read error: ") + std::strerror(errno));
        if (k == 0) {
          eof_ = true;
          return false;
        }
        dst += k;
        n -= k;
        continue;
      }
      if (begin_ == end_ && !Fill()) return false;
      const size_t k = std::min(n, end_ - begin_);
      std::memcpy(dst, buffer_.data() + begin_, k);
      begin_ += k;
      dst += k;
      n -= k;
    }
    return true;
  }
  bool GetChar(char* c) {
    if (begin_ == end_ && !Fill()) return false;
    *c = buffer_[begin_++];
    return true;
  }
  bool ReadLine(std::string* line) {
    line->clear();
    char c;
    bool any = false;
    while (GetChar(&c)) {
      any = true;
      if (c == '\n') break;
      if (c != '\r') line->push_back(c);
      if (line->size() > 65536) Fail("header line too long (not a PLY file?)");
    }
    return any;
  }
  bool NextToken(std::string* token) {
    token->clear();
    char c;
    while (GetChar(&c)) {
      if (!std::isspace(static_cast<unsigned char>(c))) {
        token->push_back(c);
        break;
      }
    }
    if (token->empty()) return false;
    while (GetChar(&c)) {
      if (std::isspace(static_cast<unsigned char>(c))) break;
      token->push_back(c);
    }
    return true;
  }

  // ---- header
  void ParseHeader() {
    std::string line;
    if (!ReadLine(&line) || line != "ply") Fail("not a PLY file (the first line is not 'ply')");
    bool have_format = false;
    for (;;) {
      if (!ReadLine(&line)) Fail("truncated header (no 'end_header')");
      const std::vector<std::string> w = SplitWords(line);
      if (w.empty()) continue;
      if (w[0] == "end_header") break;
      if (w[0] == "format") {
        if (w.size() != 3) Fail("bad format line '" + line + "'");
        if (w[1] == "ascii")
          header_.format = PlyFormat::kAscii;
        else if (w[1] == "binary_little_endian")
          header_.format = PlyFormat::kBinaryLittleEndian;
        else if (w[1] == "binary_big_endian")
          header_.format = PlyFormat::kBinaryBigEndian;
        else
          Fail("unknown PLY format '" + w[1] + "'");
        if (w[2] != "1.0") Fail("unsupported PLY version '" + w[2] + "'");
        have_format = true;
      } else if (w[0] == "comment") {
        const std::string text = line.size() > 8 ? line.substr(line.find("comment") + 8) : "";
        if (w.size() == 5 && w[1] == "offset") {
          for (int k = 0; k < 3; ++k) {
            char* endp = nullptr;
            header_.offset[k] = std::strtod(w[2 + k].c_str(), &endp);
            if (*endp != '\0' || !std::isfinite(header_.offset[k])) {
              Fail("bad 'comment offset' line '" + line + "'");
            }
          }
          header_.has_offset = true;
        } else {
          header_.comments.push_back(text);
        }
      } else if (w[0] == "obj_info") {
        // ignored
      } else if (w[0] == "element") {
        if (w.size() != 3) Fail("bad element line '" + line + "'");
        PlyElement e;
        e.name = w[1];
        char* endp = nullptr;
        const long long n = std::strtoll(w[2].c_str(), &endp, 10);
        if (*endp != '\0' || n < 0) Fail("bad count in '" + line + "'");
        e.count = n;
        header_.elements.push_back(e);
      } else if (w[0] == "property") {
        if (header_.elements.empty()) Fail("property before any element: '" + line + "'");
        PlyProperty p;
        if (w.size() == 3) {
          if (!ParseType(w[1], &p.type)) Fail("unknown property type in '" + line + "'");
          p.name = w[2];
        } else if (w.size() == 5 && w[1] == "list") {
          p.is_list = true;
          if (!ParseType(w[2], &p.count_type) || IsFloatType(p.count_type) ||
              !ParseType(w[3], &p.type)) {
            Fail("bad list property '" + line + "'");
          }
          p.name = w[4];
        } else {
          Fail("bad property line '" + line + "'");
        }
        PlyElement& e = header_.elements.back();
        if (e.Find(p.name) >= 0) Fail("property '" + p.name + "' declared twice");
        e.properties.push_back(p);
      } else {
        Fail("unknown header line '" + line + "'");
      }
    }
    if (!have_format) Fail("no 'format' line in the header");
  }

  // A header may declare any count: before anything is allocated for it, the
  // rows must fit in what the file holds (a binary row takes at least its
  // scalars and list counts, an ASCII one a character and a separator per
  // property, any row at least a byte).
  void CheckCountsFitTheFile() {
    const long here = std::ftell(file_);
    if (here < 0 || std::fseek(file_, 0, SEEK_END) != 0) return;  // not seekable: reads check
    const long size = std::ftell(file_);
    std::fseek(file_, here, SEEK_SET);
    const double data_bytes = static_cast<double>(size - here) + static_cast<double>(end_ - begin_);
    double need = 0;
    for (const auto& e : header_.elements) {
      double row = 0;
      for (const auto& p : e.properties) {
        if (header_.format == PlyFormat::kAscii) {
          row += 2;
        } else {
          row += TypeSize(p.is_list ? p.count_type : p.type);
        }
      }
      need += static_cast<double>(e.count) * std::max(1.0, row);
      if (need > data_bytes) {
        Fail("truncated data: element '" + e.name + "' declares " + std::to_string(e.count) +
             " rows, more than the file's " + std::to_string(static_cast<int64_t>(data_bytes)) +
             " data bytes can hold");
      }
    }
  }

  // ---- data
  double Decode(const char* p, PlyType t) const {
    char tmp[8];
    const int n = TypeSize(t);
    std::memcpy(tmp, p, n);
    if (header_.format == PlyFormat::kBinaryBigEndian) std::reverse(tmp, tmp + n);
    switch (t) {
      case PlyType::kInt8: {
        int8_t v;
        std::memcpy(&v, tmp, 1);
        return v;
      }
      case PlyType::kUint8: {
        uint8_t v;
        std::memcpy(&v, tmp, 1);
        return v;
      }
      case PlyType::kInt16: {
        int16_t v;
        std::memcpy(&v, tmp, 2);
        return v;
      }
      case PlyType::kUint16: {
        uint16_t v;
        std::memcpy(&v, tmp, 2);
        return v;
      }
      case PlyType::kInt32: {
        int32_t v;
        std::memcpy(&v, tmp, 4);
        return v;
      }
      case PlyType::kUint32: {
        uint32_t v;
        std::memcpy(&v, tmp, 4);
        return v;
      }
      case PlyType::kFloat32: {
        float v;
        std::memcpy(&v, tmp, 4);
        return v;
      }
      case PlyType::kFloat64: {
        double v;
        std::memcpy(&v, tmp, 8);
        return v;
      }
    }
    return 0.0;
  }

  [[noreturn]] void Truncated(const PlyElement& e, int64_t row) const {
    Fail("truncated data: element '" + e.name + "' declares " + std::to_string(e.count) +
         " rows but the file ends at row " + std::to_string(row));
  }

  double AsciiValue(const PlyElement& e, int64_t row, const PlyProperty& p) {
    if (!NextToken(&token_)) Truncated(e, row);
    char* endp = nullptr;
    const double v = std::strtod(token_.c_str(), &endp);
    if (*endp != '\0') {
      Fail("element '" + e.name + "' row " + std::to_string(row) + ": property '" + p.name +
           "' is not a number ('" + token_ + "')");
    }
    return v;
  }

  int64_t ListCount(const PlyElement& e, int64_t row, const PlyProperty& p, double v) const {
    if (!(v >= 0) || v != std::floor(v) || v > 1e6) {
      Fail("element '" + e.name + "' row " + std::to_string(row) + ": bad list length for '" +
           p.name + "'");
    }
    return static_cast<int64_t>(v);
  }

  void ReadElement(int index, bool wanted, const RowFn& fn, const BlockFn* block_fn) {
    const PlyElement& e = header_.elements[index];
    const size_t np = e.properties.size();
    std::vector<double> scalars(np, std::numeric_limits<double>::quiet_NaN());
    std::vector<std::vector<double>> lists(np);
    const bool binary = header_.format != PlyFormat::kAscii;
    if (binary && e.AllScalar()) {
      const size_t stride = e.Stride();
      std::vector<size_t> offsets(np);
      size_t off = 0;
      for (size_t k = 0; k < np; ++k) {
        offsets[k] = off;
        off += TypeSize(e.properties[k].type);
      }
      // Blocks of about 8 MB (the count was checked against the file's size).
      const int64_t block_rows =
          std::max<int64_t>(1, std::min<int64_t>(e.count, (1 << 23) / std::max<size_t>(1, stride)));
      std::vector<char> block;
      ResizeOnHugePages(&block, static_cast<size_t>(block_rows) * stride);
      for (int64_t row0 = 0; row0 < e.count; row0 += block_rows) {
        ThrowIfInterrupted("reading " + path_);  // SIGINT/SIGTERM: between blocks (130/143)
        const int64_t n = std::min(block_rows, e.count - row0);
        const size_t bytes = static_cast<size_t>(n) * stride;
        if (!ReadBytes(block.data(), bytes)) Truncated(e, row0);
        if (block_fn) (*block_fn)(block.data(), row0, n);
        if (!wanted) continue;
        for (int64_t r = 0; r < n; ++r) {
          const char* base = block.data() + static_cast<size_t>(r) * stride;
          for (size_t k = 0; k < np; ++k) {
            scalars[k] = Decode(base + offsets[k], e.properties[k].type);
          }
          fn(index, row0 + r, scalars.data(), lists);
        }
      }
      return;
    }
    char tmp[8];
    for (int64_t row = 0; row < e.count; ++row) {
      if ((row & kInterruptCheckRowMask) == 0) ThrowIfInterrupted("reading " + path_);
      for (size_t k = 0; k < np; ++k) {
        const PlyProperty& p = e.properties[k];
        if (!p.is_list) {
          if (binary) {
            if (!ReadBytes(tmp, TypeSize(p.type))) Truncated(e, row);
            scalars[k] = Decode(tmp, p.type);
          } else {
            scalars[k] = AsciiValue(e, row, p);
          }
          continue;
        }
        double c;
        if (binary) {
          if (!ReadBytes(tmp, TypeSize(p.count_type))) Truncated(e, row);
          c = Decode(tmp, p.count_type);
        } else {
          c = AsciiValue(e, row, p);
        }
        const int64_t n = ListCount(e, row, p, c);
        lists[k].resize(n);
        for (int64_t i = 0; i < n; ++i) {
          if (binary) {
            if (!ReadBytes(tmp, TypeSize(p.type))) Truncated(e, row);
            lists[k][i] = Decode(tmp, p.type);
          } else {
            lists[k][i] = AsciiValue(e, row, p);
          }
        }
      }
      if (wanted) fn(index, row, scalars.data(), lists);
    }
  }

  void CheckEnd() {
    if (header_.format == PlyFormat::kAscii) {
      if (NextToken(&token_)) {
        Fail("data continues after the last element ('" + token_ +
             "'): the counts in the header are wrong");
      }
    } else {
      char c;
      if (GetChar(&c)) {
        Fail("data continues after the last element: the counts in the header are wrong");
      }
    }
  }

  std::string path_;
  std::FILE* file_ = nullptr;
  std::vector<char> buffer_;
  size_t begin_ = 0;
  size_t end_ = 0;
  bool eof_ = false;
  PlyHeader header_;
  std::string token_;
};

std::string RowWhere(const std::string& element, int64_t row) {
  return "element '" + element + "' row " + std::to_string(row);
}

// Column indices of required properties; BadInput naming the missing one.
int Require(const PlyReader& reader, const PlyElement& e, const std::string& name) {
  const int k = e.Find(name);
  if (k < 0) reader.Fail("missing property '" + name + "' in element '" + e.name + "'");
  if (e.properties[k].is_list) reader.Fail("property '" + name + "' is a list, expected a scalar");
  return k;
}

int Optional(const PlyElement& e, const std::string& name) {
  const int k = e.Find(name);
  if (k >= 0 && e.properties[k].is_list) return -1;
  return k;
}

double FiniteValue(const PlyReader& reader, const PlyElement& e, int64_t row, int k, double x) {
  if (!std::isfinite(x)) {
    reader.Fail(RowWhere(e.name, row) + ": property '" + e.properties[k].name + "' is " +
                (std::isnan(x) ? "NaN" : "infinite"));
  }
  return x;
}

double Finite(const PlyReader& reader, const PlyElement& e, int64_t row, const double* v, int k) {
  return FiniteValue(reader, e, row, k, v[k]);
}

// Visits the rows of element `vi` as `row_fn(row, get)`, `get(k)` the value
// of property k: in blocks straight from a binary file (each property
// decoded at its byte offset), else through ReadAll's rows. `parallel`: the
// row_fn may run on several threads at once (rows disjoint), and a binary
// block's rows are split among the cores; the error thrown is the first in
// file order, as one thread would throw it.
template <typename RowFnT>
void ForEachRow(PlyReader& reader, int vi, const RowFnT& row_fn, bool parallel = false) {
  const PlyElement& v = reader.header().elements[vi];
  if (reader.CanReadInBlocks(vi)) {
    const size_t np = v.properties.size();
    std::vector<size_t> offsets(np);
    std::vector<PlyType> types(np);
    for (size_t k = 0; k < np; ++k) {
      offsets[k] = PlyReader::PropertyOffset(v, static_cast<int>(k));
      types[k] = v.properties[k].type;
    }
    const size_t stride = v.Stride();
    auto rows_of = [&](const char* rows, int64_t row0, int64_t begin, int64_t end) {
      for (int64_t r = begin; r < end; ++r) {
        const char* base = rows + static_cast<size_t>(r) * stride;
        row_fn(row0 + r, [&](int k) { return reader.DecodeAt(base, offsets[k], types[k]); });
      }
    };
    const int cores = parallel ? EffectiveNumThreads(0) : 1;
    std::vector<std::exception_ptr> errors(static_cast<size_t>(cores));
    reader.ReadAllInBlocks(vi, [&](const char* rows, int64_t row0, int64_t n) {
      const int threads = n >= 8192 ? cores : 1;  // a small block is not worth a thread
      if (threads == 1) {
        rows_of(rows, row0, 0, n);
        return;
      }
      const int64_t per = (n + threads - 1) / threads;
      ParallelFor(
          0, threads,
          [&](int64_t part, int) {
            try {
              rows_of(rows, row0, part * per, std::min(n, (part + 1) * per));
            } catch (...) {
              errors[static_cast<size_t>(part)] = std::current_exception();
            }
          },
          threads);
      for (const std::exception_ptr& e : errors) {
        if (e) std::rethrow_exception(e);
      }
    });
    return;
  }
  std::vector<bool> wanted(reader.header().elements.size(), false);
  wanted[vi] = true;
  reader.ReadAll(wanted,
                 [&](int, int64_t row, const double* val, const std::vector<std::vector<double>>&) {
                   row_fn(row, [val](int k) { return val[k]; });
                 });
}

const PlyElement& RequireElement(const PlyReader& reader, const std::string& name, int* index) {
  const auto& els = reader.header().elements;
  for (size_t i = 0; i < els.size(); ++i) {
    if (els[i].name == name) {
      *index = static_cast<int>(i);
      return els[i];
    }
  }
  reader.Fail("no element '" + name + "' in the header");
}

void ReturnComments(const PlyReader& reader, std::vector<std::string>* comments) {
  if (comments) *comments = reader.header().comments;
}

// ---------------------------------------------------------------------------
// Writer.

struct PlyColumn {
  std::string name;
  PlyType type;
};

class PlyWriter {
 public:
  PlyWriter(const std::string& path, const PlyWriteOptions& options)
      : path_(path), out_(path), binary_(options.binary) {
    std::string error;
    if (!options.IsValid(&error)) throw std::invalid_argument("PLY writer: " + error);
    file_ = std::fopen(out_.temp_path().c_str(), "wb");
    if (!file_) throw BadInput(path, std::string("cannot write: ") + std::strerror(errno));
  }
  ~PlyWriter() {
    if (file_) std::fclose(file_);
  }
  PlyWriter(const PlyWriter&) = delete;
  PlyWriter& operator=(const PlyWriter&) = delete;

  void Header(const Eigen::Vector3d& origin, const std::vector<std::string>& comments,
              const std::string& element, int64_t count, const std::vector<PlyColumn>& columns,
              const std::string& list_element = "", int64_t list_count = 0) {
    std::string h = "ply\nformat ";
    h += binary_ ? "binary_little_endian 1.0\n" : "ascii 1.0\n";
    if (origin != Eigen::Vector3d::Zero()) {
      char buf[128];
      std::snprintf(buf, sizeof(buf), "comment offset %.17g %.17g %.17g\n", origin.x(), origin.y(),
                    origin.z());
      h += buf;
    }
    for (const auto& c : comments) {
      if (c.find('\n') != std::string::npos) throw BadInput(path_, "a comment spans lines");
      if (origin != Eigen::Vector3d::Zero() && c.rfind("offset ", 0) == 0) continue;
      h += "comment " + c + "\n";
    }
    h += "element " + element + " " + std::to_string(count) + "\n";
    for (const auto& c : columns) h += "property " + TypeName(c.type) + " " + c.name + "\n";
    if (!list_element.empty()) {
      h += "element " + list_element + " " + std::to_string(list_count) + "\n";
      h += "property list uchar int vertex_indices\n";
    }
    h += "end_header\n";
    Put(h.data(), h.size());
  }

  void Float(float v) {
    if (binary_) {
      Put(&v, 4);
    } else {
      char buf[32];
      const int n = std::snprintf(buf, sizeof(buf), "%.9g", v);
      Sep();
      Put(buf, n);
    }
  }
  void Double(double v) {
    if (binary_) {
      Put(&v, 8);
    } else {
      char buf[40];
      const int n = std::snprintf(buf, sizeof(buf), "%.17g", v);
      Sep();
      Put(buf, n);
    }
  }
  void Uchar(uint8_t v) {
    if (binary_) {
      Put(&v, 1);
    } else {
      char buf[8];
      const int n = std::snprintf(buf, sizeof(buf), "%u", static_cast<unsigned>(v));
      Sep();
      Put(buf, n);
    }
  }
  void Int(int32_t v) {
    if (binary_) {
      Put(&v, 4);
    } else {
      char buf[16];
      const int n = std::snprintf(buf, sizeof(buf), "%d", v);
      Sep();
      Put(buf, n);
    }
  }
  void Uint(uint32_t v) {
    if (binary_) {
      Put(&v, 4);
    } else {
      char buf[16];
      const int n = std::snprintf(buf, sizeof(buf), "%u", v);
      Sep();
      Put(buf, n);
    }
  }
  void EndRow() {
    if (!binary_) Put("\n", 1);
    first_in_row_ = true;
  }

  void Commit() {
    const bool flushed = std::fflush(file_) == 0;
    const int err = errno;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    if (!ok_ || !flushed || !closed) {
      throw BadInput(path_, std::string("cannot write: ") + std::strerror(err));
    }
    out_.Commit();
  }

 private:
  static std::string TypeName(PlyType t) {
    switch (t) {
      case PlyType::kInt8:
        return "char";
      case PlyType::kUint8:
        return "uchar";
      case PlyType::kInt16:
        return "short";
      case PlyType::kUint16:
        return "ushort";
      case PlyType::kInt32:
        return "int";
      case PlyType::kUint32:
        return "uint";
      case PlyType::kFloat32:
        return "float";
      case PlyType::kFloat64:
        return "double";
    }
    return "float";
  }
  void Sep() {
    if (!first_in_row_) Put(" ", 1);
    first_in_row_ = false;
  }
  void Put(const void* p, size_t n) {
    if (std::fwrite(p, 1, n, file_) != n) ok_ = false;
  }

  std::string path_;
  AtomicOutput out_;
  bool binary_;
  std::FILE* file_ = nullptr;
  bool ok_ = true;
  bool first_in_row_ = true;
};

int FRestCount(int sh_degree) { return 3 * ((sh_degree + 1) * (sh_degree + 1) - 1); }

void CheckSplats(const std::string& path, const GaussianSplats& s) {
  const size_t n = s.size();
  const size_t k = static_cast<size_t>(s.NumShCoefficients());
  if (s.sh_degree < 0 || s.sh_degree > 3) throw BadInput(path, "SH degree must be 0..3");
  if (s.positions.size() != 3 * n || s.sh.size() != 3 * k * n || s.log_scales.size() != 3 * n ||
      s.rotations.size() != 4 * n) {
    throw std::invalid_argument("WriteSplatsPly: inconsistent GaussianSplats array sizes");
  }
}

}  // namespace

// ---------------------------------------------------------------------------
// Splats.

GaussianSplats ReadSplatsPly(const std::string& path, std::vector<std::string>* comments) {
  PlyReader reader(path);
  const PlyHeader& h = reader.header();
  int vi = -1;
  const PlyElement& v = RequireElement(reader, "vertex", &vi);
  // An empty element is zero splats (as zero points or an empty mesh): the
  // render then says there is no extent to cover (exit 2) unless the view is given.

  const int px = Require(reader, v, "x"), py = Require(reader, v, "y"),
            pz = Require(reader, v, "z");
  int dc[3];
  for (int c = 0; c < 3; ++c) dc[c] = Require(reader, v, "f_dc_" + std::to_string(c));
  const int op = Require(reader, v, "opacity");
  int sc[3], rot[4];
  for (int c = 0; c < 3; ++c) sc[c] = Require(reader, v, "scale_" + std::to_string(c));
  for (int c = 0; c < 4; ++c) rot[c] = Require(reader, v, "rot_" + std::to_string(c));

  int num_rest = 0;
  for (const auto& p : v.properties) {
    if (p.name.rfind("f_rest_", 0) == 0) ++num_rest;
  }
  int degree = -1;
  for (int d = 0; d <= 3; ++d) {
    if (num_rest == FRestCount(d)) degree = d;
  }
  if (degree < 0) {
    reader.Fail("wrong number of f_rest_* properties: " + std::to_string(num_rest) +
                " (expected 0, 9, 24 or 45 for SH degree 0..3)");
  }
  std::vector<int> rest(num_rest);
  for (int r = 0; r < num_rest; ++r) rest[r] = Require(reader, v, "f_rest_" + std::to_string(r));

  GaussianSplats s;
  s.sh_degree = degree;
  if (h.has_offset) s.origin = h.offset;
  const size_t n = static_cast<size_t>(v.count);
  const int k = s.NumShCoefficients();
  ResizeOnHugePages(&s.positions, 3 * n);
  ResizeOnHugePages(&s.sh, 3 * static_cast<size_t>(k) * n);
  ResizeOnHugePages(&s.opacity_logit, n);
  ResizeOnHugePages(&s.log_scales, 3 * n);
  ResizeOnHugePages(&s.rotations, 4 * n);

  ForEachRow(
      reader, vi,
      [&](int64_t row, const auto& get) {
        auto val = [&](int k) { return FiniteValue(reader, v, row, k, get(k)); };
        const size_t i = static_cast<size_t>(row);
        s.positions[3 * i + 0] = static_cast<float>(val(px));
        s.positions[3 * i + 1] = static_cast<float>(val(py));
        s.positions[3 * i + 2] = static_cast<float>(val(pz));
        float* sh = &s.sh[i * k * 3];
        for (int c = 0; c < 3; ++c) {
          sh[c] = static_cast<float>(val(dc[c]));
          for (int j = 1; j < k; ++j)
            sh[j * 3 + c] = static_cast<float>(val(rest[c * (k - 1) + j - 1]));
        }
        s.opacity_logit[i] = static_cast<float>(val(op));
        for (int c = 0; c < 3; ++c) {
          const double ls = val(sc[c]);
          if (ls > 80.0)
            reader.Fail(RowWhere(v.name, row) + ": scale_" + std::to_string(c) + " = " +
                        std::to_string(ls) + " (log scale) overflows");
          s.log_scales[3 * i + c] = static_cast<float>(ls);
        }
        double norm2 = 0.0;
        for (int c = 0; c < 4; ++c) {
          const double q = val(rot[c]);
          s.rotations[4 * i + c] = static_cast<float>(q);
          norm2 += q * q;
        }
        if (!(norm2 > 1e-20)) reader.Fail(RowWhere(v.name, row) + ": rotation rot_0..3 is zero");
      },
      /*parallel=*/true);  // each row writes its own splat
  ReturnComments(reader, comments);
  return s;
}

void WriteSplatsPly(const std::string& path, const GaussianSplats& s,
                    const std::vector<std::string>& comments, const PlyWriteOptions& options) {
  CheckSplats(path, s);
  const int k = s.NumShCoefficients();
  std::vector<PlyColumn> cols;
  for (const char* c : {"x", "y", "z"}) cols.push_back({c, PlyType::kFloat32});
  if (options.write_normals) {
    for (const char* c : {"nx", "ny", "nz"}) cols.push_back({c, PlyType::kFloat32});
  }
  for (int c = 0; c < 3; ++c) cols.push_back({"f_dc_" + std::to_string(c), PlyType::kFloat32});
  for (int r = 0; r < 3 * (k - 1); ++r) {
    cols.push_back({"f_rest_" + std::to_string(r), PlyType::kFloat32});
  }
  cols.push_back({"opacity", PlyType::kFloat32});
  for (int c = 0; c < 3; ++c) cols.push_back({"scale_" + std::to_string(c), PlyType::kFloat32});
  for (int c = 0; c < 4; ++c) cols.push_back({"rot_" + std::to_string(c), PlyType::kFloat32});

  PlyWriter w(path, options);
  w.Header(s.origin, comments, "vertex", static_cast<int64_t>(s.size()), cols);
  for (size_t i = 0; i < s.size(); ++i) {
    for (int c = 0; c < 3; ++c) w.Float(s.positions[3 * i + c]);
    if (options.write_normals) {
      for (int c = 0; c < 3; ++c) w.Float(0.0f);
    }
    const float* sh = &s.sh[i * k * 3];
    for (int c = 0; c < 3; ++c) w.Float(sh[c]);
    for (int c = 0; c < 3; ++c) {
      for (int j = 1; j < k; ++j) w.Float(sh[j * 3 + c]);
    }
    w.Float(s.opacity_logit[i]);
    for (int c = 0; c < 3; ++c) w.Float(s.log_scales[3 * i + c]);
    for (int c = 0; c < 4; ++c) w.Float(s.rotations[4 * i + c]);
    w.EndRow();
  }
  w.Commit();
}

// ---------------------------------------------------------------------------
// Points.

namespace {

struct ColorColumns {
  int k[3] = {-1, -1, -1};
  double scale = 1.0;  // 255 for float colours
  bool present() const { return k[0] >= 0; }
};

ColorColumns FindColors(const PlyReader& reader, const PlyElement& v) {
  ColorColumns cc;
  for (const char* prefix : {"", "diffuse_"}) {
    const std::string p(prefix);
    const int r = Optional(v, p + "red"), g = Optional(v, p + "green"), b = Optional(v, p + "blue");
    if (r < 0 && g < 0 && b < 0) continue;
    if (r < 0 || g < 0 || b < 0) reader.Fail("colour needs all of red, green, blue");
    cc.k[0] = r;
    cc.k[1] = g;
    cc.k[2] = b;
    cc.scale = IsFloatType(v.properties[r].type) ? 255.0 : 1.0;
    return cc;
  }
  return cc;
}

// `get(k)`: the row's value of property k.
template <typename Get>
Eigen::Matrix<uint8_t, 3, 1> ReadColor(const PlyReader& reader, const PlyElement& e, int64_t row,
                                       const Get& get, const ColorColumns& cc) {
  Eigen::Matrix<uint8_t, 3, 1> rgb;
  for (int c = 0; c < 3; ++c) {
    const double x = FiniteValue(reader, e, row, cc.k[c], get(cc.k[c])) * cc.scale;
    rgb[c] = static_cast<uint8_t>(std::clamp(std::lround(x), 0L, 255L));
  }
  return rgb;
}

}  // namespace

PointCloud ReadPointsPly(const std::string& path, std::vector<std::string>* comments) {
  PlyReader reader(path);
  const PlyHeader& h = reader.header();
  int vi = -1;
  const PlyElement& v = RequireElement(reader, "vertex", &vi);
  const int px = Require(reader, v, "x"), py = Require(reader, v, "y"),
            pz = Require(reader, v, "z");
  const ColorColumns cc = FindColors(reader, v);
  const int nx = Optional(v, "nx"), ny = Optional(v, "ny"), nz = Optional(v, "nz");
  const bool has_normals = nx >= 0 && ny >= 0 && nz >= 0;
  const int tl = Optional(v, "track_length");

  PointCloud cloud;
  if (h.has_offset) cloud.origin = h.offset;
  const size_t n = static_cast<size_t>(v.count);
  ResizeOnHugePages(&cloud.positions, n);
  if (cc.present()) cloud.colors.resize(n);
  if (has_normals) cloud.normals.resize(n);
  if (tl >= 0) cloud.track_lengths.resize(n);
  ForEachRow(reader, vi, [&](int64_t row, const auto& get) {
    auto val = [&](int k) { return FiniteValue(reader, v, row, k, get(k)); };
    const size_t i = static_cast<size_t>(row);
    cloud.positions[i] = Eigen::Vector3d(val(px), val(py), val(pz));
    if (cc.present()) cloud.colors[i] = ReadColor(reader, v, row, get, cc);
    if (has_normals) {
      cloud.normals[i] = Eigen::Vector3f(static_cast<float>(val(nx)), static_cast<float>(val(ny)),
                                         static_cast<float>(val(nz)));
    }
    if (tl >= 0) cloud.track_lengths[i] = static_cast<uint32_t>(std::clamp(val(tl), 0.0, 4.0e9));
  });
  ReturnComments(reader, comments);
  return cloud;
}

void WritePointsPly(const std::string& path, const PointCloud& cloud,
                    const std::vector<std::string>& comments, const PlyWriteOptions& options) {
  const size_t n = cloud.size();
  const bool colors = !cloud.colors.empty();
  const bool normals = !cloud.normals.empty();
  const bool tracks = !cloud.track_lengths.empty();
  if ((colors && cloud.colors.size() != n) || (normals && cloud.normals.size() != n) ||
      (tracks && cloud.track_lengths.size() != n)) {
    throw std::invalid_argument("WritePointsPly: inconsistent PointCloud array sizes");
  }
  const PlyType pt = options.double_positions ? PlyType::kFloat64 : PlyType::kFloat32;
  std::vector<PlyColumn> cols = {{"x", pt}, {"y", pt}, {"z", pt}};
  if (normals) {
    for (const char* c : {"nx", "ny", "nz"}) cols.push_back({c, PlyType::kFloat32});
  }
  if (colors) {
    for (const char* c : {"red", "green", "blue"}) cols.push_back({c, PlyType::kUint8});
  }
  if (tracks) cols.push_back({"track_length", PlyType::kUint32});
  PlyWriter w(path, options);
  w.Header(cloud.origin, comments, "vertex", static_cast<int64_t>(n), cols);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      if (options.double_positions)
        w.Double(cloud.positions[i][c]);
      else
        w.Float(static_cast<float>(cloud.positions[i][c]));
    }
    if (normals) {
      for (int c = 0; c < 3; ++c) w.Float(cloud.normals[i][c]);
    }
    if (colors) {
      for (int c = 0; c < 3; ++c) w.Uchar(cloud.colors[i][c]);
    }
    if (tracks) w.Uint(cloud.track_lengths[i]);
    w.EndRow();
  }
  w.Commit();
}

// ---------------------------------------------------------------------------
// Meshes.

TriangleMesh ReadMeshPly(const std::string& path, std::vector<std::string>* comments) {
  PlyReader reader(path);
  const PlyHeader& h = reader.header();
  int vi = -1, fi = -1;
  const PlyElement& v = RequireElement(reader, "vertex", &vi);
  const PlyElement& f = RequireElement(reader, "face", &fi);
  const int px = Require(reader, v, "x"), py = Require(reader, v, "y"),
            pz = Require(reader, v, "z");
  const ColorColumns cc = FindColors(reader, v);
  int list = f.Find("vertex_indices");
  if (list < 0) list = f.Find("vertex_index");
  if (list < 0 || !f.properties[list].is_list) {
    reader.Fail("element 'face' has no list property 'vertex_indices'");
  }
  if (IsFloatType(f.properties[list].type)) reader.Fail("face indices must be integers");

  TriangleMesh mesh;
  if (h.has_offset) mesh.origin = h.offset;
  mesh.vertices.resize(static_cast<size_t>(v.count));
  if (cc.present()) mesh.colors.resize(static_cast<size_t>(v.count));
  mesh.faces.reserve(static_cast<size_t>(f.count));
  std::vector<bool> wanted(h.elements.size(), false);
  wanted[vi] = wanted[fi] = true;
  reader.ReadAll(wanted, [&](int e, int64_t row, const double* val,
                             const std::vector<std::vector<double>>& lists) {
    if (e == vi) {
      const size_t i = static_cast<size_t>(row);
      mesh.vertices[i] =
          Eigen::Vector3d(Finite(reader, v, row, val, px), Finite(reader, v, row, val, py),
                          Finite(reader, v, row, val, pz));
      if (cc.present())
        mesh.colors[i] = ReadColor(
            reader, v, row, [val](int k) { return val[k]; }, cc);
      return;
    }
    if (fi < vi) reader.Fail("element 'face' comes before element 'vertex'");
    const std::vector<double>& idx = lists[list];
    if (idx.size() < 3) {
      reader.Fail(RowWhere(f.name, row) + ": a face needs at least 3 vertices, has " +
                  std::to_string(idx.size()));
    }
    for (double x : idx) {
      if (!(x >= 0) || x >= static_cast<double>(v.count)) {
        reader.Fail(RowWhere(f.name, row) + ": vertex index " + std::to_string(x) +
                    " out of range (" + std::to_string(v.count) + " vertices)");
      }
    }
    for (size_t t = 1; t + 1 < idx.size(); ++t) {
      mesh.faces.emplace_back(static_cast<int>(idx[0]), static_cast<int>(idx[t]),
                              static_cast<int>(idx[t + 1]));
    }
  });
  ReturnComments(reader, comments);
  return mesh;
}

void WriteMeshPly(const std::string& path, const TriangleMesh& mesh,
                  const std::vector<std::string>& comments, const PlyWriteOptions& options) {
  const size_t n = mesh.vertices.size();
  const bool colors = !mesh.colors.empty();
  if (colors && mesh.colors.size() != n) {
    throw std::invalid_argument("WriteMeshPly: inconsistent TriangleMesh array sizes");
  }
  const PlyType pt = options.double_positions ? PlyType::kFloat64 : PlyType::kFloat32;
  std::vector<PlyColumn> cols = {{"x", pt}, {"y", pt}, {"z", pt}};
  if (colors) {
    for (const char* c : {"red", "green", "blue"}) cols.push_back({c, PlyType::kUint8});
  }
  PlyWriter w(path, options);
  w.Header(mesh.origin, comments, "vertex", static_cast<int64_t>(n), cols, "face",
           static_cast<int64_t>(mesh.faces.size()));
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      if (options.double_positions)
        w.Double(mesh.vertices[i][c]);
      else
        w.Float(static_cast<float>(mesh.vertices[i][c]));
    }
    if (colors) {
      for (int c = 0; c < 3; ++c) w.Uchar(mesh.colors[i][c]);
    }
    w.EndRow();
  }
  for (const auto& f : mesh.faces) {
    w.Uchar(3);
    for (int c = 0; c < 3; ++c) {
      if (f[c] < 0 || static_cast<size_t>(f[c]) >= n) {
        throw std::invalid_argument("WriteMeshPly: face index out of range");
      }
      w.Int(f[c]);
    }
    w.EndRow();
  }
  w.Commit();
}

}  // namespace geoalign
