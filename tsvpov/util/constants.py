"""Tolerances and fixed numbers, named once."""

import math

#: §3.1: Z(u) below the tooth tip. It only has to keep R/Z finite: with clamping
#: (docs/paper-notes.md, note 1) any |R|/ε beyond 1 gives pickup probability 0.
TOOTH_EPSILON = 1e-12

#: Boundary curve corners closer than this, relative to the hairstyle's size, meet.
CORNER_TOLERANCE = 1e-6

#: A patch whose normal length |dS/ds × dS/dt| falls below this, relative to the
#: square of its size, has no usable normal there (collapsed edge or zero area).
DEGENERATE_NORMAL = 1e-9

#: Samples per parameter direction when a patch is checked for degeneracy.
DEGENERACY_SAMPLES = 33

#: Samples along t when the gaps between tooth paths are checked.
TOOTH_GAP_SAMPLES = 129

#: Seed-sequence spawn keys: randomness of each stage is drawn from its own stream,
#: so changing one stage (say, adding a comb pass) leaves the others' draws alone.
STREAM_INITIAL = 0
STREAM_COMB = 1
STREAM_SHADOW = 2
STREAM_VARIATION = 3
STREAM_FREE = 4
STREAM_HAIRLINE = 5
#: The shade stage's: each strand's variation in light (tsvpov.shade.fibre).
STREAM_LIGHT = 6

#: The largest number of segments one strand may have in a .hair file (uint16 count).
HAIR_MAX_SEGMENTS = 65535

#: Strand samples mapped to world space per chunk: large enough to amortise numpy's
#: per-call cost, small enough that temporaries are reused rather than page-faulted in.
WORLD_CHUNK = 1 << 15

#: The largest seed: seeds are stored as uint64 in .npz files and must also fit a
#: signed 64-bit integer, which is what TOML integers are.
MAX_SEED = 2**63 - 1

#: The most hairs a patch (or a --hairs override) may ask for. Larger grooms are refused
#: before any work; the per-patch sample budget below usually binds first.
MAX_HAIRS = 10_000_000

#: Cells one TSV may have: L·M·N, each holding an int64 count and a float64 density.
MAX_CELLS = 10_000_000

#: Strand samples of one patch: 8 bytes × 3 coordinates each, in several arrays.
MAX_SAMPLES_PER_PATCH = 50_000_000

#: 1/φ, the golden ratio's inverse: successive multiples modulo 1 are as evenly spread
#: as any sequence can be (a rank-1 lattice). Used for the initial strands' depths and
#: for the accumulation buffer's sub-pixel offsets.
INV_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0

#: The smallest length a direction is divided by when it is normalised: keeps 0/0 at
#: 0 (a light or the eye exactly on a strand sample) instead of NaN.
TINY_LENGTH = 1e-300

#: The smallest root-to-tip distance of a strand whose colour is laid along its axis
#: (smooth strands): a strand shorter than this is treated as this long.
MIN_STRAND_AXIS = 1e-9

#: The largest coordinate a file may give (points, camera, lights, centre, poses, head
#: vertices), in world units: far beyond any head, and far from where float64 arithmetic
#: on squares and cross products overflows or POV-Ray loses precision.
MAX_COORDINATE = 1e6

#: The smallest non-zero magnitude of a coordinate: below it, squares underflow and
#: subnormal numbers make the geometry meaningless. Smaller values are refused.
MIN_COORDINATE = 1e-9

#: Head mesh files: bytes read at most, and triangles rendered at most.
MAX_HEAD_BYTES = 256 * 2**20
MAX_HEAD_FACES = 2_000_000

#: The largest hairstyle or animation file read, in bytes: real ones are a few kilobytes.
MAX_INPUT_BYTES = 4 * 2**20

#: A dynamics checkpoint is read only up to this many times the size of this animation's
#: own, or this many bytes if more: room for one another (larger) animation wrote there, so
#: that it can be told stale and passed over, and no room for a file that fills memory.
CHECKPOINT_SIZE_FACTOR = 4
CHECKPOINT_MIN_LIMIT = 16 * 2**20
#: Bytes a checkpoint takes besides its arrays, at most: per member, its zip headers and
#: its ``.npy`` header; and once, the end of the zip.
CHECKPOINT_OVERHEAD = 1024

#: |forward · y| above which the camera looks (nearly) straight up or down, and "up" in
#: the image is taken from -z instead of +y, whose cross product with forward vanishes.
CAMERA_VERTICAL = 0.999
