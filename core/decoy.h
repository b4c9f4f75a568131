#pragma once

#include <string>

#include "alper/core/dataset.h"

namespace alper {

// A decoy of a dataset: the same rover data (frames, poses, odometry,
// calibration), the orbital products of another place. The orthoimage, the
// DTM and the rock catalogue are point-reflected through the centre of the
// map, so the ground the rover sees has no counterpart near its pose except
// by chance, in a map of the same density, texture and relief statistics.
// Every fix a localiser gives on a decoy is a false alarm: campaigns on
// decoys measure a method's false-alarm rate (docs/campaigns.md).
//
// `out` must not exist or be an empty folder (nothing is overwritten). Rover
// files are hard-linked where the file system allows, copied otherwise;
// derived/ is not carried over. Throws alper::Error naming the file on failure,
// or when the orthoimage and the DTM do not share a centre.
void WriteDecoyDataset(const Dataset& source, const std::string& out);

}  // namespace alper
