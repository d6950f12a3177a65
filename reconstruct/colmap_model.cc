#include "reconstruct/colmap_model.h"

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_set>

#include "core/error.h"
#include "core/file_util.h"

namespace geoalign {
namespace fs = std::filesystem;

Eigen::Vector3d ColmapImage::ProjectionCenter() const {
  return cam_from_world.Inverse().translation;
}

int ColmapImage::NumPoints3D() const {
  int n = 0;
  for (const auto& p : points2D) n += p.point3D_id != kInvalidPoint3DId;
  return n;
}

size_t ColmapModel::NumObservations() const {
  size_t n = 0;
  for (const auto& p : points) n += p.track.size();
  return n;
}

double ColmapModel::MeanTrackLength() const {
  return points.empty() ? 0.0 : static_cast<double>(NumObservations()) / points.size();
}

double ColmapModel::MeanObservationsPerImage() const {
  return images.empty() ? 0.0 : static_cast<double>(NumObservations()) / images.size();
}

const Camera* ColmapModel::FindCamera(uint32_t camera_id) const {
  for (const auto& c : cameras) {
    if (static_cast<uint32_t>(c.camera_id) == camera_id) return &c;
  }
  return nullptr;
}

const ColmapImage* ColmapModel::FindImage(uint32_t image_id) const {
  for (const auto& im : images) {
    if (im.image_id == image_id) return &im;
  }
  return nullptr;
}

std::unordered_map<uint32_t, size_t> ColmapModel::ImageIndexById() const {
  std::unordered_map<uint32_t, size_t> index;
  for (size_t i = 0; i < images.size(); ++i) index[images[i].image_id] = i;
  return index;
}

std::unordered_map<uint32_t, size_t> ColmapModel::CameraIndexById() const {
  std::unordered_map<uint32_t, size_t> index;
  for (size_t i = 0; i < cameras.size(); ++i) index[cameras[i].camera_id] = i;
  return index;
}

bool ColmapModel::IsConsistent(std::string* error) const {
  const auto cam_index = CameraIndexById();
  const auto img_index = ImageIndexById();
  if (cam_index.size() != cameras.size()) return *error = "duplicate camera id", false;
  if (img_index.size() != images.size()) return *error = "duplicate image id", false;
  for (const auto& c : cameras) {
    if (!c.IsValid(error)) return false;
  }
  std::unordered_map<uint64_t, size_t> point_index;
  for (size_t i = 0; i < points.size(); ++i) point_index[points[i].point3D_id] = i;
  if (point_index.size() != points.size()) return *error = "duplicate point3D id", false;
  for (const auto& im : images) {
    if (!cam_index.count(im.camera_id)) {
      return *error = "image " + std::to_string(im.image_id) + " has unknown camera " +
                      std::to_string(im.camera_id),
             false;
    }
    for (const auto& p : im.points2D) {
      if (p.point3D_id != kInvalidPoint3DId && !point_index.count(p.point3D_id)) {
        return *error = "image " + std::to_string(im.image_id) + " refers to unknown point3D " +
                        std::to_string(p.point3D_id),
               false;
      }
    }
  }
  for (const auto& p : points) {
    for (const auto& t : p.track) {
      auto it = img_index.find(t.image_id);
      if (it == img_index.end()) {
        return *error = "point3D " + std::to_string(p.point3D_id) + " has unknown image " +
                        std::to_string(t.image_id),
               false;
      }
      const auto& im = images[it->second];
      if (t.point2D_idx >= im.points2D.size() ||
          im.points2D[t.point2D_idx].point3D_id != static_cast<int64_t>(p.point3D_id)) {
        return *error = "point3D " + std::to_string(p.point3D_id) + " track disagrees with image " +
                        std::to_string(t.image_id),
               false;
      }
    }
  }
  return true;
}

void ColmapModel::Transform(const Sim3& new_from_old) {
  for (auto& p : points) p.xyz = new_from_old * p.xyz;
  // x_old = old_from_new * x_new; cam = R_c x_old + t_c, scaled by s so the
  // camera frame is metric in the new units: cam' = s * cam.
  const Eigen::Quaterniond r = new_from_old.rotation;
  for (auto& im : images) {
    const Eigen::Quaterniond rc = im.cam_from_world.rotation;
    const Eigen::Quaterniond new_r = (rc * r.conjugate()).normalized();
    const Eigen::Vector3d new_t =
        new_from_old.scale * im.cam_from_world.translation - (new_r * new_from_old.translation);
    im.cam_from_world = Rigid3(new_r, new_t);
  }
}

// ---------------------------------------------------------------- binary

namespace {

class BinaryReader {
 public:
  explicit BinaryReader(const fs::path& path) : path_(path), data_(ReadFileToString(path)) {}
  template <typename T>
  T Read() {
    T value;
    Need(sizeof(T));
    std::memcpy(&value, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::string ReadCString() {
    const size_t end = data_.find('\0', pos_);
    if (end == std::string::npos) Fail("unterminated image name");
    std::string s = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  // Count of items of at least `min_item_bytes` each; rejects counts the
  // file cannot hold (a corrupt header must not allocate terabytes).
  uint64_t ReadCount(size_t min_item_bytes) {
    const uint64_t n = Read<uint64_t>();
    if (min_item_bytes > 0 && n > (data_.size() - pos_) / min_item_bytes) {
      Fail("count " + std::to_string(n) + " larger than the file can hold");
    }
    return n;
  }
  bool AtEnd() const { return pos_ == data_.size(); }
  [[noreturn]] void Fail(const std::string& what) const {
    throw BadInput(path_.string(),
                   "corrupt COLMAP binary file: " + what + " at byte " + std::to_string(pos_));
  }

 private:
  void Need(size_t n) {
    if (pos_ + n > data_.size()) Fail("truncated");
  }
  fs::path path_;
  std::string data_;
  size_t pos_ = 0;
};

class BinaryWriter {
 public:
  template <typename T>
  void Write(T value) {
    buffer_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void WriteCString(const std::string& s) {
    buffer_.append(s);
    buffer_.push_back('\0');
  }
  const std::string& bytes() const { return buffer_; }

 private:
  std::string buffer_;
};

std::vector<Camera> ReadCamerasBinary(const fs::path& path) {
  BinaryReader in(path);
  std::vector<Camera> cameras(in.ReadCount(4 + 4 + 8 + 8));
  for (auto& c : cameras) {
    c.camera_id = static_cast<int>(in.Read<uint32_t>());
    const int model_id = in.Read<int32_t>();
    try {
      c.model = CameraModelFromId(model_id);
    } catch (const std::invalid_argument& e) {
      throw BadInput(path.string(), e.what());
    }
    c.width = static_cast<int>(in.Read<uint64_t>());
    c.height = static_cast<int>(in.Read<uint64_t>());
    c.params.resize(CameraModelNumParams(c.model));
    for (auto& p : c.params) p = in.Read<double>();
  }
  if (!in.AtEnd()) in.Fail("trailing bytes");
  return cameras;
}

// An image's pose as COLMAP stored it. Its quaternions are unit already, and
// normalizing one again can move its last bits (a Brighton model's images.bin
// written back differed in 4 bytes), so only a quaternion that is not unit
// to 1e-12 is normalized.
Rigid3 PoseFromColmap(double qw, double qx, double qy, double qz, const Eigen::Vector3d& t) {
  const Eigen::Quaterniond q(qw, qx, qy, qz);
  Rigid3 pose;
  pose.rotation = std::abs(q.squaredNorm() - 1.0) < 1e-12 ? q : q.normalized();
  pose.translation = t;
  return pose;
}

std::vector<ColmapImage> ReadImagesBinary(const fs::path& path) {
  BinaryReader in(path);
  std::vector<ColmapImage> images(in.ReadCount(4 + 7 * 8 + 4 + 1 + 8));
  for (auto& im : images) {
    im.image_id = in.Read<uint32_t>();
    const double qw = in.Read<double>(), qx = in.Read<double>(), qy = in.Read<double>(),
                 qz = in.Read<double>();
    Eigen::Vector3d t;
    for (int k = 0; k < 3; ++k) t[k] = in.Read<double>();
    im.cam_from_world = PoseFromColmap(qw, qx, qy, qz, t);
    im.camera_id = in.Read<uint32_t>();
    im.name = in.ReadCString();
    im.points2D.resize(in.ReadCount(24));
    for (auto& p : im.points2D) {
      p.xy.x() = in.Read<double>();
      p.xy.y() = in.Read<double>();
      p.point3D_id = static_cast<int64_t>(in.Read<uint64_t>());
    }
  }
  if (!in.AtEnd()) in.Fail("trailing bytes");
  return images;
}

std::vector<ColmapPoint3D> ReadPointsBinary(const fs::path& path) {
  BinaryReader in(path);
  std::vector<ColmapPoint3D> points(in.ReadCount(8 + 24 + 3 + 8 + 8));
  for (auto& p : points) {
    p.point3D_id = in.Read<uint64_t>();
    for (int k = 0; k < 3; ++k) p.xyz[k] = in.Read<double>();
    for (int k = 0; k < 3; ++k) p.rgb[k] = in.Read<uint8_t>();
    p.error = in.Read<double>();
    p.track.resize(in.ReadCount(8));
    for (auto& t : p.track) {
      t.image_id = in.Read<uint32_t>();
      t.point2D_idx = in.Read<uint32_t>();
    }
  }
  if (!in.AtEnd()) in.Fail("trailing bytes");
  return points;
}

// Quaternion stored as COLMAP does (w x y z), keeping the sign it had.
void WriteQuaternion(BinaryWriter* out, const Eigen::Quaterniond& q) {
  out->Write<double>(q.w());
  out->Write<double>(q.x());
  out->Write<double>(q.y());
  out->Write<double>(q.z());
}

// ---------------------------------------------------------------- text

// Lines without comments or blanks, with their line numbers.
struct TextLine {
  int number;
  std::string text;
};

std::vector<TextLine> ReadDataLines(const fs::path& path, bool keep_empty_after_data) {
  std::istringstream in(ReadFileToString(path));
  std::vector<TextLine> lines;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    size_t first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] == '#') continue;
    if (first == std::string::npos && !keep_empty_after_data) continue;
    lines.push_back({number, line});
  }
  return lines;
}

[[noreturn]] void FailText(const fs::path& path, int line, const std::string& what) {
  throw BadInput(path.string(), "line " + std::to_string(line) + ": " + what);
}

std::vector<Camera> ReadCamerasText(const fs::path& path) {
  std::vector<Camera> cameras;
  for (const auto& line : ReadDataLines(path, false)) {
    std::istringstream s(line.text);
    Camera c;
    std::string model;
    if (!(s >> c.camera_id >> model >> c.width >> c.height)) {
      FailText(path, line.number, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    }
    try {
      c.model = CameraModelFromName(model);
    } catch (const std::invalid_argument& e) {
      FailText(path, line.number, e.what());
    }
    double v;
    while (s >> v) c.params.push_back(v);
    if (static_cast<int>(c.params.size()) != CameraModelNumParams(c.model)) {
      FailText(path, line.number,
               model + " needs " + std::to_string(CameraModelNumParams(c.model)) +
                   " parameters, found " + std::to_string(c.params.size()));
    }
    cameras.push_back(std::move(c));
  }
  return cameras;
}

std::vector<ColmapImage> ReadImagesText(const fs::path& path) {
  // Two lines per image; the second (points) may be empty, so blank lines
  // are kept and paired.
  const auto lines = ReadDataLines(path, true);
  std::vector<ColmapImage> images;
  size_t i = 0;
  while (i < lines.size()) {
    if (lines[i].text.find_first_not_of(" \t") == std::string::npos) {
      ++i;  // a blank line where an image header is expected (e.g. at the end)
      continue;
    }
    std::istringstream s(lines[i].text);
    ColmapImage im;
    double qw, qx, qy, qz;
    Eigen::Vector3d t;
    if (!(s >> im.image_id >> qw >> qx >> qy >> qz >> t.x() >> t.y() >> t.z() >> im.camera_id)) {
      FailText(path, lines[i].number, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    }
    // The name is the rest of the line (it may hold spaces).
    std::string rest;
    std::getline(s, rest);
    const size_t first = rest.find_first_not_of(" \t");
    if (first == std::string::npos) FailText(path, lines[i].number, "missing image name");
    im.name = rest.substr(first);
    im.cam_from_world = PoseFromColmap(qw, qx, qy, qz, t);
    if (i + 1 < lines.size()) {
      std::istringstream p(lines[i + 1].text);
      ColmapPoint2D pt;
      while (p >> pt.xy.x()) {
        if (!(p >> pt.xy.y() >> pt.point3D_id)) {
          FailText(path, lines[i + 1].number, "expected triples X Y POINT3D_ID");
        }
        im.points2D.push_back(pt);
      }
      if (!p.eof()) FailText(path, lines[i + 1].number, "unreadable 2D point");
    }
    images.push_back(std::move(im));
    i += 2;
  }
  return images;
}

std::vector<ColmapPoint3D> ReadPointsText(const fs::path& path) {
  std::vector<ColmapPoint3D> points;
  for (const auto& line : ReadDataLines(path, false)) {
    std::istringstream s(line.text);
    ColmapPoint3D p;
    int r, g, b;
    if (!(s >> p.point3D_id >> p.xyz.x() >> p.xyz.y() >> p.xyz.z() >> r >> g >> b >> p.error)) {
      FailText(path, line.number, "expected POINT3D_ID X Y Z R G B ERROR TRACK[]");
    }
    if (r < 0 || r > 255 || g < 0 || g > 255 || b < 0 || b > 255) {
      FailText(path, line.number, "colour out of 0..255");
    }
    p.rgb = Eigen::Matrix<uint8_t, 3, 1>(r, g, b);
    ColmapTrackElement t;
    while (s >> t.image_id) {
      if (!(s >> t.point2D_idx)) FailText(path, line.number, "odd track entry");
      p.track.push_back(t);
    }
    if (!s.eof()) FailText(path, line.number, "unreadable track");
    points.push_back(std::move(p));
  }
  return points;
}

std::ostringstream MakeTextStream() {
  std::ostringstream out;
  out.precision(17);  // as COLMAP 3.8
  return out;
}

std::string CamerasText(const ColmapModel& model) {
  auto out = MakeTextStream();
  out << "# Camera list with one line of data per camera:\n"
      << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      << "# Number of cameras: " << model.cameras.size() << "\n";
  for (const auto& c : model.cameras) {
    out << c.camera_id << " " << CameraModelName(c.model) << " " << c.width << " " << c.height;
    for (double p : c.params) out << " " << p;
    out << "\n";
  }
  return out.str();
}

std::string ImagesText(const ColmapModel& model) {
  auto out = MakeTextStream();
  out << "# Image list with two lines of data per image:\n"
      << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
      << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
      << "# Number of images: " << model.images.size()
      << ", mean observations per image: " << model.MeanObservationsPerImage() << "\n";
  for (const auto& im : model.images) {
    const auto& q = im.cam_from_world.rotation;
    const auto& t = im.cam_from_world.translation;
    out << im.image_id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
        << t.x() << " " << t.y() << " " << t.z() << " " << im.camera_id << " " << im.name << "\n";
    bool first = true;
    for (const auto& p : im.points2D) {
      if (!first) out << " ";
      first = false;
      out << p.xy.x() << " " << p.xy.y() << " " << p.point3D_id;
    }
    out << "\n";
  }
  return out.str();
}

std::string PointsText(const ColmapModel& model) {
  auto out = MakeTextStream();
  out << "# 3D point list with one line of data per point:\n"
      << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      << "# Number of points: " << model.points.size()
      << ", mean track length: " << model.MeanTrackLength() << "\n";
  for (const auto& p : model.points) {
    out << p.point3D_id << " " << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " "
        << int(p.rgb[0]) << " " << int(p.rgb[1]) << " " << int(p.rgb[2]) << " " << p.error;
    for (const auto& t : p.track) out << " " << t.image_id << " " << t.point2D_idx;
    out << "\n";
  }
  return out.str();
}

void CheckConsistent(const ColmapModel& model, const fs::path& dir) {
  std::string error;
  if (!model.IsConsistent(&error)) {
    throw BadInput(dir.string(), "inconsistent COLMAP model: " + error);
  }
}

}  // namespace

ColmapModelFormat DetectColmapModelFormat(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(dir / "cameras.bin", ec)) return ColmapModelFormat::kBinary;
  if (fs::exists(dir / "cameras.txt", ec)) return ColmapModelFormat::kText;
  throw BadInput(dir.string(), "not a COLMAP model folder (no cameras.bin or cameras.txt)");
}

ColmapModel ReadColmapModel(const fs::path& dir) {
  return DetectColmapModelFormat(dir) == ColmapModelFormat::kBinary ? ReadColmapModelBinary(dir)
                                                                    : ReadColmapModelText(dir);
}

ColmapModel ReadColmapModelBinary(const fs::path& dir) {
  ColmapModel model;
  model.cameras = ReadCamerasBinary(dir / "cameras.bin");
  model.images = ReadImagesBinary(dir / "images.bin");
  model.points = ReadPointsBinary(dir / "points3D.bin");
  CheckConsistent(model, dir);
  return model;
}

ColmapModel ReadColmapModelText(const fs::path& dir) {
  ColmapModel model;
  model.cameras = ReadCamerasText(dir / "cameras.txt");
  model.images = ReadImagesText(dir / "images.txt");
  model.points = ReadPointsText(dir / "points3D.txt");
  CheckConsistent(model, dir);
  return model;
}

void WriteColmapModel(const ColmapModel& model, const fs::path& dir, ColmapModelFormat format) {
  if (format == ColmapModelFormat::kBinary) {
    WriteColmapModelBinary(model, dir);
  } else {
    WriteColmapModelText(model, dir);
  }
}

void WriteColmapModelBinary(const ColmapModel& model, const fs::path& dir) {
  {
    BinaryWriter out;
    out.Write<uint64_t>(model.cameras.size());
    for (const auto& c : model.cameras) {
      out.Write<uint32_t>(static_cast<uint32_t>(c.camera_id));
      out.Write<int32_t>(static_cast<int32_t>(c.model));
      out.Write<uint64_t>(static_cast<uint64_t>(c.width));
      out.Write<uint64_t>(static_cast<uint64_t>(c.height));
      for (double p : c.params) out.Write<double>(p);
    }
    WriteFileAtomic(dir / "cameras.bin", out.bytes());
  }
  {
    BinaryWriter out;
    out.Write<uint64_t>(model.images.size());
    for (const auto& im : model.images) {
      out.Write<uint32_t>(im.image_id);
      WriteQuaternion(&out, im.cam_from_world.rotation);
      for (int k = 0; k < 3; ++k) out.Write<double>(im.cam_from_world.translation[k]);
      out.Write<uint32_t>(im.camera_id);
      out.WriteCString(im.name);
      out.Write<uint64_t>(im.points2D.size());
      for (const auto& p : im.points2D) {
        out.Write<double>(p.xy.x());
        out.Write<double>(p.xy.y());
        out.Write<uint64_t>(static_cast<uint64_t>(p.point3D_id));
      }
    }
    WriteFileAtomic(dir / "images.bin", out.bytes());
  }
  {
    BinaryWriter out;
    out.Write<uint64_t>(model.points.size());
    for (const auto& p : model.points) {
      out.Write<uint64_t>(p.point3D_id);
      for (int k = 0; k < 3; ++k) out.Write<double>(p.xyz[k]);
      for (int k = 0; k < 3; ++k) out.Write<uint8_t>(p.rgb[k]);
      out.Write<double>(p.error);
      out.Write<uint64_t>(p.track.size());
      for (const auto& t : p.track) {
        out.Write<uint32_t>(t.image_id);
        out.Write<uint32_t>(t.point2D_idx);
      }
    }
    WriteFileAtomic(dir / "points3D.bin", out.bytes());
  }
}

void WriteColmapModelText(const ColmapModel& model, const fs::path& dir) {
  WriteFileAtomic(dir / "cameras.txt", CamerasText(model));
  WriteFileAtomic(dir / "images.txt", ImagesText(model));
  WriteFileAtomic(dir / "points3D.txt", PointsText(model));
}

void WriteColmapModelFolderAtomic(const ColmapModel& model, const fs::path& dir,
                                  ColmapModelFormat format) {
  const fs::path parent = dir.parent_path().empty() ? fs::path(".") : dir.parent_path();
  fs::create_directories(parent);
  const fs::path temp = parent / (dir.filename().string() + ".tmp-" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(temp, ec);
  WriteColmapModel(model, temp, format);
  const fs::path old = parent / (dir.filename().string() + ".old-" + std::to_string(::getpid()));
  fs::remove_all(old, ec);
  if (fs::exists(dir, ec)) fs::rename(dir, old, ec);
  fs::rename(temp, dir, ec);
  if (ec) {
    fs::remove_all(temp);
    throw BadInput(dir.string(), "cannot write the model folder: " + ec.message());
  }
  fs::remove_all(old, ec);
}

}  // namespace geoalign
