// MRPT rawlogs: 3D observations as scans (streamed, two passes), and the simple map writer.
#include <barymap/mrpt/conversions.hpp>
#include <barymap/mrpt/rawlog_source.hpp>

// MRPT's point maps define PCD helpers inline once PCL's headers are seen (ours come first via the
// front end) and then need PCL's PCD I/O declared.
#include <pcl/io/pcd_io.h>

#include <mrpt/io/CFileGZInputStream.h>
#include <mrpt/maps/CPointsMapXYZI.h>
#include <mrpt/maps/CSimpleMap.h>
#include <mrpt/maps/CSimplePointsMap.h>
#include <mrpt/obs/CObservation3DRangeScan.h>
#include <mrpt/obs/CObservationPointCloud.h>
#include <mrpt/obs/CObservationRotatingScan.h>
#include <mrpt/obs/CObservationVelodyneScan.h>
#include <mrpt/obs/CRawlog.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/poses/CPose3DPDFGaussian.h>
#include <mrpt/serialization/CArchive.h>
#include <mrpt/system/datetime.h>

#include <algorithm>
#include <deque>
#include <filesystem>
#include <stdexcept>

namespace barymap::mrpt {

namespace {

using ::mrpt::obs::CObservation;

std::string className(const CObservation& obs) {
  std::string name = obs.GetRuntimeClass()->className;
  const auto colons = name.rfind("::");
  return colons == std::string::npos ? name : name.substr(colons + 2);
}

bool supported(const CObservation& obs) {
  return dynamic_cast<const ::mrpt::obs::CObservationPointCloud*>(&obs) ||
         dynamic_cast<const ::mrpt::obs::CObservationVelodyneScan*>(&obs) ||
         dynamic_cast<const ::mrpt::obs::CObservation3DRangeScan*>(&obs);
}

bool is3d(const CObservation& obs) {
  return supported(obs) || dynamic_cast<const ::mrpt::obs::CObservationRotatingScan*>(&obs);
}

// Streams a rawlog's observations (alone, or one by one out of sensory frames) in order.
class ObservationStream {
 public:
  explicit ObservationStream(const std::string& path) : path_(path) {
    if (!std::filesystem::is_regular_file(path)) throw std::runtime_error("'" + path + "' is not a file");
    if (!file_.open(path)) throw std::runtime_error("cannot open rawlog '" + path + "'");
  }
  // The next observation, or null at the end. Objects are read one by one, as CRawlog's own
  // loader does: an observation; a sensory frame (with or without actions before it); a whole
  // CRawlog stored as one object; actions and anything else are passed over.
  CObservation::Ptr next() {
    while (pending_.empty()) {
      ::mrpt::serialization::CSerializable::Ptr obj;
      try {
        archive_ >> obj;
      } catch (const ::mrpt::serialization::CExceptionEOF&) {
        return nullptr;
      } catch (const std::exception& e) {
        throw std::runtime_error("rawlog '" + path_ + "', entry " + std::to_string(entry_) + ": " +
                                 firstLine(e.what()));
      }
      ++entry_;
      add(obj);
    }
    CObservation::Ptr obs = pending_.front();
    pending_.pop_front();
    return obs;
  }

  static std::string firstLine(const std::string& text) {
    return text.substr(0, text.find('\n', text.find("Message:") + 1));
  }

 private:
  std::string path_;
  ::mrpt::io::CFileGZInputStream file_;
  ::mrpt::serialization::CArchiveStreamBase<::mrpt::io::CFileGZInputStream> archive_{file_};
  std::deque<CObservation::Ptr> pending_;
  size_t entry_ = 0;

  void add(const ::mrpt::serialization::CSerializable::Ptr& obj) {
    if (auto obs = std::dynamic_pointer_cast<CObservation>(obj)) {
      pending_.push_back(obs);
    } else if (auto frame = std::dynamic_pointer_cast<::mrpt::obs::CSensoryFrame>(obj)) {
      for (const auto& o : *frame) pending_.push_back(o);
    } else if (auto rawlog = std::dynamic_pointer_cast<::mrpt::obs::CRawlog>(obj)) {
      for (size_t k = 0; k < rawlog->size(); ++k) add(rawlog->getAsGeneric(k));
    }
  }
};

void composeInto(const ::mrpt::poses::CPose3D& sensor, float x, float y, float z, io::PointXYZI& out) {
  double gx, gy, gz;
  sensor.composePoint(x, y, z, gx, gy, gz);
  out.x = static_cast<float>(gx), out.y = static_cast<float>(gy), out.z = static_cast<float>(gz);
}

// An observation as points in the vehicle frame and raw per-point stamps (seconds) when it has them.
void toPoints(const CObservation& obs, std::vector<io::PointXYZI>& points, std::vector<double>* raw_time) {
  points.clear();
  if (raw_time) raw_time->clear();
  ::mrpt::poses::CPose3D sensor;
  obs.getSensorPose(sensor);
  if (const auto* pc = dynamic_cast<const ::mrpt::obs::CObservationPointCloud*>(&obs)) {
    pc->load();  // externally stored clouds
    if (!pc->pointcloud) throw std::runtime_error("the observation has no point cloud");
    const auto* xyzi = dynamic_cast<const ::mrpt::maps::CPointsMapXYZI*>(pc->pointcloud.get());
    const size_t n = pc->pointcloud->size();
    points.resize(n);
    for (size_t k = 0; k < n; ++k) {
      float x, y, z;
      pc->pointcloud->getPointFast(k, x, y, z);
      composeInto(sensor, x, y, z, points[k]);
      points[k].intensity = xyzi ? xyzi->getPointIntensity_fast(k) : 0.0f;
    }
    return;
  }
  if (const auto* velodyne = dynamic_cast<const ::mrpt::obs::CObservationVelodyneScan*>(&obs)) {
    if (velodyne->calibration.empty()) throw std::runtime_error("the Velodyne scan has no calibration");
    ::mrpt::obs::CObservationVelodyneScan copy(*velodyne);
    ::mrpt::obs::CObservationVelodyneScan::TGeneratePointCloudParameters params;
    params.minDistance = 0.0f;  // range limits are barymap's (input.min_range, max_range)
    params.generatePerPointTimestamp = raw_time != nullptr;
    copy.generatePointCloud(params);
    const auto& cloud = copy.point_cloud;
    points.resize(cloud.size());
    for (size_t k = 0; k < cloud.size(); ++k) {
      composeInto(sensor, cloud.x[k], cloud.y[k], cloud.z[k], points[k]);
      points[k].intensity = cloud.intensity[k];
    }
    if (raw_time && cloud.timestamp.size() == cloud.size())
      for (const auto& t : cloud.timestamp) raw_time->push_back(::mrpt::Clock::toDouble(t));
    return;
  }
  if (const auto* depth = dynamic_cast<const ::mrpt::obs::CObservation3DRangeScan*>(&obs)) {
    depth->load();
    ::mrpt::maps::CSimplePointsMap unprojected;
    ::mrpt::obs::T3DPointsProjectionParams params;
    params.takeIntoAccountSensorPoseOnRobot = true;
    const_cast<::mrpt::obs::CObservation3DRangeScan*>(depth)->unprojectInto(unprojected, params);
    points.resize(unprojected.size());
    for (size_t k = 0; k < unprojected.size(); ++k) {
      float x, y, z;
      unprojected.getPointFast(k, x, y, z);
      points[k] = {x, y, z, 0.0f};
    }
    return;
  }
  throw std::runtime_error(className(obs) +
                           " cannot be turned into points (MRPT 2.5 keeps no beam elevations with it)");
}

std::string listSensors(const std::vector<RawlogSensor>& sensors) {
  std::string list;
  for (const RawlogSensor& s : sensors)
    list += (list.empty() ? "" : ", ") + s.label + " [" + s.type + ", " + std::to_string(s.observations) + "]";
  return list.empty() ? "none" : list;
}

}  // namespace

std::vector<RawlogSensor> rawlogSensors(const std::string& path) {
  ObservationStream stream(path);
  std::vector<RawlogSensor> sensors;
  while (const CObservation::Ptr obs = stream.next()) {
    const std::string type = className(*obs);
    auto it = std::find_if(sensors.begin(), sensors.end(),
                           [&](const RawlogSensor& s) { return s.label == obs->sensorLabel && s.type == type; });
    if (it == sensors.end()) it = sensors.insert(sensors.end(), {obs->sensorLabel, type, 0, supported(*obs)});
    ++it->observations;
  }
  return sensors;
}

struct RawlogScanSource::Impl {
  std::string path, label;
  frontend::ScanList list;
  // The reading pass: observations of the chosen sensor, in order, one ahead of the last read.
  mutable std::unique_ptr<ObservationStream> stream;
  mutable size_t next_index = 0;

  CObservation::Ptr nextOfSensor() const {
    while (const CObservation::Ptr obs = stream->next())
      if (obs->sensorLabel == label && is3d(*obs)) return obs;
    return nullptr;
  }
};

RawlogScanSource::RawlogScanSource(const std::string& path, const std::string& sensor_label)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  std::vector<RawlogSensor> sensors = rawlogSensors(path);
  std::vector<RawlogSensor> usable;
  for (const RawlogSensor& s : sensors)
    if (s.supported) usable.push_back(s);
  const auto named = [&](const std::vector<RawlogSensor>& list) {
    return std::find_if(list.begin(), list.end(), [&](const RawlogSensor& s) { return s.label == sensor_label; });
  };
  if (!sensor_label.empty()) {
    if (named(usable) == usable.end())
      throw std::invalid_argument("--sensor-label " + sensor_label + ": '" + path + "' has no 3D sensor of that label" +
                                  (named(sensors) != sensors.end() ? " that barymap can read" : "") +
                                  "; the 3D sensors barymap reads: " + listSensors(usable) +
                                  " (all: " + listSensors(sensors) + ")");
    impl_->label = sensor_label;
  } else {
    std::vector<std::string> labels;
    for (const RawlogSensor& s : usable)
      if (std::find(labels.begin(), labels.end(), s.label) == labels.end()) labels.push_back(s.label);
    if (labels.size() != 1)
      throw std::invalid_argument("'" + path + "' has " + (labels.empty() ? "no" : "several") +
                                  " 3D sensors barymap reads (" + listSensors(usable) +
                                  "; all: " + listSensors(sensors) + ")" +
                                  (labels.empty() ? "" : ": choose one with --sensor-label"));
    impl_->label = labels[0];
  }
  ObservationStream stream(path);
  while (const CObservation::Ptr obs = stream.next()) {
    if (obs->sensorLabel != impl_->label || !is3d(*obs)) continue;
    frontend::ScanFile f;
    f.name = impl_->label + "[" + std::to_string(impl_->list.files.size()) + "]";
    f.time = ::mrpt::Clock::toDouble(obs->timestamp);
    impl_->list.files.push_back(f);
  }
  impl_->list.time_source = "timestamps of " + impl_->label;
}

RawlogScanSource::~RawlogScanSource() = default;
const frontend::ScanList& RawlogScanSource::scans() const { return impl_->list; }
const std::string& RawlogScanSource::sensorLabel() const { return impl_->label; }
std::string RawlogScanSource::description() const { return "sensor " + impl_->label + " of '" + impl_->path + "'"; }

bool RawlogScanSource::read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const {
  std::vector<io::PointXYZI> points;
  std::vector<double> raw_time;
  try {
    if (!impl_->stream || index < impl_->next_index) {
      impl_->stream = std::make_unique<ObservationStream>(impl_->path);
      impl_->next_index = 0;
    }
    CObservation::Ptr obs;
    while (impl_->next_index <= index) {
      obs = impl_->nextOfSensor();
      ++impl_->next_index;
      if (!obs) throw std::runtime_error("the rawlog ended before this observation");
    }
    toPoints(*obs, points, time ? &raw_time : nullptr);
  } catch (const std::exception& e) {
    error = ObservationStream::firstLine(e.what());
    cloud.clear();
    return false;
  }
  return frontend::toScan(points, raw_time, cloud, error, time);
}

void writeSimpleMap(const std::string& path, const frontend::MappingResult& result) {
  ::mrpt::maps::CSimpleMap map;
  for (size_t k = 0; k < result.keyframe_scans.size(); ++k) {
    const auto scan = static_cast<size_t>(result.keyframe_scans[k]);
    auto pose = std::make_shared<::mrpt::poses::CPose3DPDFGaussian>();
    pose->mean = toMrpt(result.scans[scan].T_world);
    pose->cov.setZero();  // the back end gives no marginal covariances
    auto obs = ::mrpt::obs::CObservationPointCloud::Create();
    auto points = ::mrpt::maps::CPointsMapXYZI::Create();
    const frontend::Cloud::Ptr cloud_ptr = result.keyframe_map_clouds[k];  // read back if spilled
    const frontend::Cloud& cloud = *cloud_ptr;
    points->reserve(cloud.size());
    for (size_t i = 0; i < cloud.size(); ++i) {
      points->insertPointFast(cloud[i].x, cloud[i].y, cloud[i].z);
      points->setPointIntensity(i, cloud[i].intensity);
    }
    obs->pointcloud = points;
    obs->sensorLabel = "barymap";
    obs->timestamp = ::mrpt::Clock::fromDouble(result.scans[scan].file.time);
    auto frame = ::mrpt::obs::CSensoryFrame::Create();
    frame->insert(obs);
    map.insert(pose, frame);
  }
  if (!map.saveToFile(path)) throw std::runtime_error("cannot write the simple map '" + path + "'");
}

}  // namespace barymap::mrpt
