// MRPT rawlogs as a scan source, and the optimised keyframes as an MRPT simple map (optional
// component barymap::mrpt, MRPT 2.5).
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <memory>
#include <string>
#include <vector>

namespace barymap::mrpt {

struct RawlogSensor {
  std::string label;  // the observations' sensorLabel
  std::string type;   // their class, e.g. "CObservationPointCloud"
  size_t observations = 0;
  bool supported = false;  // barymap can turn them into points
};

// Every sensor of the rawlog (observations alone or in sensory frames), by label and class.
// Throws std::runtime_error naming the file when it is not a readable rawlog.
std::vector<RawlogSensor> rawlogSensors(const std::string& path);

// The 3D observations of one sensor, in rawlog order, at their timestamps, as points in the
// vehicle frame (each observation's sensorPose applied): CObservationPointCloud (with intensity
// when its map has it), CObservationVelodyneScan (with per-point time, for deskewing; its
// calibration must be in the observation) and CObservation3DRangeScan. An empty `sensor_label`
// takes the only sensor with such observations. Throws std::invalid_argument listing the sensors
// when the label is not one of them, or is empty and there are none or several.
// CObservationRotatingScan is listed but not read: MRPT 2.5 keeps no beam elevations with it, so
// its ranges cannot be turned into points.
class RawlogScanSource : public frontend::ScanSource {
 public:
  RawlogScanSource(const std::string& path, const std::string& sensor_label = "");
  ~RawlogScanSource() override;
  const frontend::ScanList& scans() const override;
  bool read(size_t index, frontend::Cloud& cloud, std::string& error, std::vector<double>* time) const override;
  std::string description() const override;
  const std::string& sensorLabel() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes the keyframes of a run as an mrpt::maps::CSimpleMap (gz-compressed, what MRPT's and
// MOLA's tools load): per keyframe its optimised pose and a CObservationPointCloud of its cloud
// at the map's resolution (keyframe frame, intensity kept), stamped with its scan's time.
void writeSimpleMap(const std::string& path, const frontend::MappingResult& result);

}  // namespace barymap::mrpt
