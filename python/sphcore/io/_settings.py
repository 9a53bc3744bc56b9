"""What the reader knows of the GADGET/SWIFT layout: block size, particle types, dataset
names, where runs say they were periodic."""

from __future__ import annotations

import re

#: Particles per block of the returned arrays, unless ``chunks`` says otherwise: 2**20 rows,
#: 24 MiB of float64 coordinates.
DEFAULT_CHUNK_ROWS = 2**20

#: The particle types of the GADGET layout: groups PartType0 to PartType5.
PART_TYPES = range(6)

#: Dataset names tried for each optional field, in this order (the first present is read).
SMOOTHING_LENGTH_NAMES = ("SmoothingLengths", "SmoothingLength", "Hsml")
DENSITY_NAMES = ("Densities", "Density")

#: Attributes that say whether the run had periodic boundaries, where a file says so:
#: (group, attribute). SWIFT writes its parameters to ``Parameters`` (as strings), SWIFT's
#: initial-condition files and some GADGET-format writers the GADGET parameter.
PERIODIC_FLAGS = (
    ("Parameters", "InitialConditions:periodic"),
    ("Parameters", "PeriodicBoundariesOn"),
    ("RuntimePars", "PeriodicBoundariesOn"),
    ("Header", "PeriodicBoundariesOn"),
)

#: A file of a multi-file snapshot: ``<stem>.<index>.hdf5`` (or ``.h5``).
_NUMBERED = re.compile(r"(?P<stem>.+)\.(?P<index>[0-9]+)(?P<suffix>\.hdf5|\.h5)")
