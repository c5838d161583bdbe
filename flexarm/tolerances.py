"""Named tolerances, in one place. Change a value here, not at the call site."""

# Arm files
GAUGE_CONDITION_MAX = 1e4      # cond of the scaled 2x2 gauge matrix above which strains cannot be solved for the tip loads
PROFILE_SAMPLES = 257          # points per segment at which EI and G are checked for sign
MAX_INT_EXPONENT = 64          # largest integer power accepted in a profile expression
MAX_EXPRESSION_CHARS = 2000
MAX_EXPRESSION_DEPTH = 60
MAX_YAML_DEPTH = 20            # arm files nest four levels; deeper is a mistake (or an attack on the reader)
MAX_YAML_NODES = 100000        # values in one arm file, counting what aliases expand to

# URDF import (flexarm import-urdf)
URDF_PARALLEL_DEG = 1e-3       # joint axes this close count as parallel, a plane this close to vertical (or horizontal) as such (rpy="1.5708" is 2e-4 deg off)
URDF_COM_REL = 1e-6            # a centre of mass within this share of the link's length of its middle (its line) is there
URDF_MIN_LENGTH_M = 1e-9       # two joints closer than this in the plane are at one place

# Beam model
SYMBOLIC_TIMEOUT_S = 8.0       # per link: past this, Castigliano integrals fall back to quadrature
QUAD_EPSREL = 1e-12            # numeric fallback's relative tolerance
QUAD_EPSABS = 0.0
QUAD_LIMIT = 200               # subintervals scipy.quad may split one piece into
SYMBOLIC_STOP_ATTEMPTS = 20    # times a timed-out derivation is asked to stop before it is abandoned
SYMBOLIC_STOP_WAIT_S = 0.05    # wait after each ask
PROGRESS_DELAY_S = 0.5         # work shorter than this shows no progress bar (flexarm.progress)
PROGRESS_POLL_S = 0.1          # how often the bar of a symbolic attempt under its timeout moves

# Identification from calibration loadings (flexarm.derive.identify, thesis ch. III)
CALIB_RANK_REL = 1e-10         # singular values of the column-scaled design below this share of the largest count as zero
CALIB_NULL_SHARE = 1e-8        # a constant with a larger component in the design's null space is not determined
CALIB_SAME_C = 1e-9            # loadings whose c = cos(theta) differ by less than this are at one orientation
CALIB_C_ZERO = 1e-12           # |cos(theta)| below this is a vertical link (cos(90 deg) rounds to 6e-17, not 0)
CALIB_VALUE_MAX = 1e150        # largest |value| in a loadings table: least squares squares it, and sqrt(DBL_MAX) ~ 1e154
CALIB_CONDITION_WARN = 1e8     # column-scaled condition number beyond which the fit is called ill-conditioned

# Kinematics / control. Thesis eq. 5.1, sqrt(dx^2 + dy^2 + dphi^2) <= 1e-4, mixes inches and rad;
# here the orientation error counts as the arc it sweeps at the reach R (the sum of the link
# lengths), sqrt(dx^2 + dy^2 + (R dphi)^2) <= POSE_TOLERANCE_REL * R, so that an arm in metres,
# inches or millimetres is compensated to the same relative accuracy (spec arm-file.md). On the
# thesis' feng3 (R = 55 in) that is 5.5e-5 in and 1e-6 rad: tighter than eq. 5.1 on both.
POSE_TOLERANCE_REL = 1e-6
REACH_MARGIN = 0.0             # distance inside the workspace boundary counted as reachable
PRINT_REL = 1e-5               # text reports print lengths to the decimal that resolves this share of the reach
MAX_CONTROL_ITERATIONS = 50

# Generated inverse kinematics (flexarm.derive.kinematics)
IK_REACH_REL = 1e-10           # discriminant a^2+b^2-k^2 down to -IK_REACH_REL*(a^2+b^2) counts as reachable (elbow straight, rounding)
IK_ONE_LINK_RADIUS_REL = 1e-9  # 1-link arm: |r^2 - (L^2+D^2)| up to this share of L^2+D^2 is on the reachable circle
IK_REACH_REL_FLOAT = 1e-5      # the same in the C float variant (float rounding is ~1e-7)
IK_ONE_LINK_RADIUS_REL_FLOAT = 1e-4
IK_TINY = 1e-200               # redundant arms' IK: below this a squared radius or a determinant counts as zero (no division by it)
IK_TINY_FLOAT = 1e-30
IK_ARC_MARGIN = 0.02           # redundant arms' IK: a seed direction outside a free link's arc goes this share of the arc inside the end where the rest of the chain is stretched or folded (singular)
IK_REDUNDANT_STEPS = 2         # redundant arms' IK: Gauss-Newton steps towards the seed (each candidate an exact solution)
IK_MAX_ANGLE = 1e4              # rad: largest |phi| and |dth_i| the IK takes (BAD_ARGUMENT beyond); reduced modulo the double 2*pi (rounding at most 4e-13 rad), in float by 2*pi in three parts (|k| < 2^11 turns keeps k*C1 exact)
LINK_LENGTH_RANGE = (1e-9, 1e9)  # a link's length the generated IK carries in every variant: its fourth power (a squared discriminant) stays a normal float
# An arm file's effects in the generated kinematics (flexarm.derive.effects, ADR 0014)
FK_EFFECT_ITERATIONS = 8       # fixed-point passes on the joint torques (compliance, backlash, terms in tau): a joint yields ~1e-2 rad per rad at most, so 8 passes reach rounding
IK_EFFECT_ITERATIONS = 12      # IK: nominal closed form repeated while lengths or shear depend on the pose (a soft link in shear needed 8: prove --closed-loop)
IK_EFFECT_NEWTON_STEPS = 5     # IK: Newton steps on the encoder angles where a joint-angle term depends on q (quadratic from a one-pass start)
IK_EFFECT_TOL = 1e-13          # last pass's change or Newton step above this (rad; lengths relative to the span) is NO_CONVERGENCE: |FK(IK(x)) - x| <= 1e-12 relative
IK_EFFECT_TOL_FLOAT = 1e-4     # the same in the C float variant
CONTROL_EFFECT_PASSES = 3      # controller with effects: deflections <-> true joint angles (their root angles) passes; each changes D by ~1e-6 of the last
# controller with history inputs (dir{j}, docs/adr/0016): IK passes choosing the direction each
# joint moves in (the last one, then the move's, then once more); C: FA_HISTORY_PASSES
CONTROL_HISTORY_PASSES = 3

# Embedded builds (embedded/build.py): the same C on ARM (under qemu) and on the host
EMBEDDED_DOUBLE_ABS = 1e-12    # double results, ARM Linux vs host: both libms are within an ulp or two
EMBEDDED_FLOAT_REL = 1e-5      # float results, relative to max(1, |host value|): float rounding is ~6e-8 per operation

# Quasi-static plant (flexarm.runtime.statics, flexarm.sim.plant)
PLANT_TOLERANCE = 1e-13        # fixed point on the deflected geometry: largest step in D/sum(L), dth, q (rad)
PLANT_MAX_ITERATIONS = 200
SECOND_ORDER_NODES = 24        # Chebyshev-Lobatto nodes per smooth piece of a link (statics: second-order); spectral, exact for degree < 24
# Second-order controller (flexarm.runtime.second_order, runtime/c/second_order.c: the same numbers)
CONTROLLER_SECOND_ORDER_NODES = 10   # nodes per smooth piece of a link in the controller's link statics: feng3's tip values to rounding (8: 1e-12, 6: 3e-9 in)
SECOND_ORDER_MAX_NODES = 60    # nodes per link the C controller holds (FA_SO_MAX_NODES): 6 pieces of 10
SECOND_ORDER_LINK_TOLERANCE = 1e-13        # fixed point of the link statics: largest step of a tip value (D, L dth, shortening) / max(1, sum L)
SECOND_ORDER_LINK_TOLERANCE_FLOAT = 1e-6   # the same in the C float variant (float rounding is ~6e-8 per operation)
SECOND_ORDER_LINK_MAX_PASSES = 40          # passes of that fixed point before NO_CONVERGENCE (feng3: 5-8)
SECOND_ORDER_MAX_ROTATION = 1.5707963      # rad: a tangent angle beyond this on a link is no equilibrium the controller answers (NO_CONVERGENCE), checked before any sine so every machine stops alike
SECOND_ORDER_PAYLOAD_MIN_C2 = 1e-2          # the payload behind the axial forces is read from the links' transverse tip forces when sum c_i^2 reaches this (some link 6 deg off vertical); else it keeps its estimate
PREDICT_INNER_ITERATIONS = 20  # predictive controller: IK <-> predicted deflections, computational (no motion)
PREDICT_INNER_TOLERANCE = 1e-12  # rad: largest joint change at which that inner fixed point stops
PREDICT_PAYLOAD_STEPS = 3      # Newton steps of the predictive controller's payload estimate

# Diagnosis (flexarm.diagnose): model selection and identifiability
RECORDING_MIN_ROWS = 6         # fewer poses cannot both fit an effect and hold poses out
NOISE_MIN = 1e-100              # a declared noise below this (computation units) would overflow the weights 1/sigma^2
RECORDING_MAX_ROWS = 2000      # the diagnosis' search grows faster than linearly in the poses (500: ~25 s, 1500: ~70 s)
ALIAS_COSINE = 0.99            # two effects whose weighted Jacobian columns have |cos| above this are aliases on this data
ALIAS_DELTA_BIC = 2.0          # a rival whose full fit is within this of the best "explains the data equally well"
IDENT_REL_SINGULAR = 1e-6      # singular values of the scaled Jacobian below this share of the largest count as rank lost
IDENT_CONDITION_MAX = 1e4      # a set of effects whose scaled Jacobian is worse conditioned than this is not identifiable
EBIC_GAMMA = 1.0               # extended BIC (Chen & Chen 2008): penalty 2*gamma*log(C(K, k)) for picking k of K candidates
OUTLIER_Z = 6.0                # a row whose residual exceeds this many robust sigmas is flagged and left out of the fit
OUTLIER_MAX_SHARE = 0.1       # more flagged rows than this share means heavy-tailed noise, not a few gross errors
SCREEN_KEEP = 5                # candidates kept after linearised screening for full nonlinear fits
MAX_EFFECTS = 3                # at most this many effects are combined to explain one recording
HELD_OUT_FOLDS = 4             # cross-validation folds behind held_out_rms_after
STRUCTURE_Z = 4.0              # residual-vs-variable correlation (Fisher z * sqrt(n-3)) above this is "structure left"
FIT_FD_STEP = 1e-3             # finite-difference step of effect parameters in scaled units (1e-4 deg for an offset)
FIT_MAX_STEPS = 25             # chord Gauss-Newton steps of one fit
FIT_STEP_TOL = 1e-7            # largest step (scaled units) at which a fit has converged
DEAD_COLUMN_REL = 1e-6         # an effect whose weighted Jacobian column is below this share of the median column has no signature on the data
STABILITY_MAX_ROWS = 30        # recordings this small also get a leave-one-out rerun of the whole search

# Hostile input (issue 12): bounds on what a file or an option may make the program do
PROFILE_BOX_REL = 1e-9         # positivity proof of EI/G: a box this share of the link wide that stays unsettled holds a zero or a pole
PROFILE_MAX_BOXES = 20000      # boxes the proof may halve before it calls the profile unprovable
ARM_NAME_MAX = 64              # characters of an arm name (file names <name>_constants.h etc. must fit the file system)
MAX_PATH_STEPS = 10000         # simulate --steps: path points per segment
MAX_TARGETS = 1000             # simulate --target, repeated
MAX_PATH_POINTS = 100000       # simulate --mode path: --steps times the segments (each point a control loop)
# Open world (flexarm.diagnose.structure, .dictionary, .open_search)
STRUCTURE_NEIGHBOURS = 5       # a pose's residual predicted by the mean of its k nearest poses in one variable
STRUCTURE_PERMUTATIONS = 199   # shuffles of the residual behind the smoother test's p-value
STRUCTURE_P = 0.01             # smoother test: p below this is structure left ("not explained") ...
STRUCTURE_MIN_SHARE = 0.15     # ... when the neighbours share at least this much of the residual (smaller structure, about 0.4 of the noise's RMS, is noted, not modelled)
STRUCTURE_MAX_ROWS = 1500      # the smoother test looks at a fixed random subset of larger recordings
NOISE_EXCESS_P = 1e-3          # declared noise: chi-square p below this ...
NOISE_EXCESS_RATIO = 1.25      # ... and RMS above this many declared sigmas is structure left (encoder quantisation is not in a sensor's noise)
NOISE_SUSPICIOUS_RATIO = 0.5   # RMS below this share of the declared noise: the declaration is suspicious
OPEN_MIN_ROWS = 20             # fewer poses cannot support a dictionary of candidate terms
MAX_TERMS = 2                  # at most this many terms are added to explain one recording
OPEN_SCREEN_KEEP = 4           # groups kept after linearised screening for full fits
OPEN_MIN_GAIN = 10.0           # a term (or an effect chosen with terms) must improve the extended BIC by this much: very strong evidence, for a dictionary this large is a repair to make

