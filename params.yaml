# The parameters of the DVC pipeline (dvc repro): every key of the packaged defaults
# (pipeline/data/params_default.yaml, which documents each one), edited here. SI units.
model:
  osim_path: null                 # null: the packaged LFB model (pipeline/data/lfb)
  # Maximal active muscle stress (seeds 000 and 003: 0.6 MPa, after Ghezelbash et al. 2018).
  sigma_max_pa: 6.0e+5
  # Per-group maximal stress (seed 003 uses group values, after Ghezelbash, El Ouaaid et al.
  # 2018, Table 3, not reproduced here): null = sigma_max_pa.
  sigma_max_by_group_pa: {RA: null, EO: null, IO: null, Ps: null, QL: null, MF: null, IL: null,
                          LTpT: null, LTpL: null, LD: null}
  # Specific tension that turns the model file's max_isometric_force into a PCSA. The LFB file
  # does not state one; by default it is taken equal to sigma_max, so the file's strengths are
  # the maximal active forces. Set your model's value here.
  model_specific_tension_pa: 6.0e+5
  # Passive (fibre) muscle force, neglected by default as in seed 003 for upright tasks (the LFB
  # default pose stretches many fascicles past optimal length; see pipeline/data/lfb/README.md).
  passive_muscle_force: false
  # Segment masses and centres of mass: from the model file (osim: each OpenSim body's own
  # inertial data, docs/model.md section 2) or seed 000 Table 1 (seed000).
  masses: osim
  # The body mass of the subject the model file's masses belong to (they are scaled by the
  # subject's mass over this). null: the reference subject's (the packaged LFB file is taken to
  # be him, as for its geometry); a file already scaled to the subject: the subject's mass.
  osim_subject_mass_kg: null
  # A lab's model file already scaled to the subject (OpenSim's Scale tool): true uses its
  # geometry, muscle strengths and masses as the subject's own (no second scaling; the masses
  # are scaled by the subject's mass over osim_subject_mass_kg, null: the subject's mass, i.e.
  # used as they are). The motion segments (trunk_model.yaml, the reference subject's) are
  # still scaled to the subject's height and mass. false: the file is the reference subject.
  osim_is_scaled: false
scaling:
  muscle_area_sex_factor: {F: 1.0, M: 1.0}
  disc_area_sex_factor: {F: 1.0, M: 1.0}
equilibrium:
  max_iterations: 600              # assumption: a cap (light subjects converge slowly: 355, 425 in tests/test_equilibrium.py)
  force_change_tol: 0.01          # seed 003: < 1 % change of muscle forces between iterations
  residual_tol_rel: 1.0e-6        # level residual / max(|external moment|, 1 N m) accepted as 0
  osqp_eps: 1.0e-4                # OSQP eps_abs = eps_rel (the active set is then solved exactly)
  osqp_max_iter: 20000
  # The rhythm prior (docs/model.md section 5): the segmental rotations may depart from the
  # lumbar rhythm by d_k (summing to zero: the measured T11-S1 rotation is kept), resisted by
  # the passive segments and priced by their size against the between-subject spread of
  # segmental rotation, sum (d_k / sigma_k)^2 / 2 (sigma_k: trunk_model.yaml
  # rhythm_variability), and bounded by max_sigmas sigma_k.
  rhythm_prior:
    max_sigmas: 4.0
    sd_scale: 1.0                 # multiplies every sigma_k (1: the published spread)
  # EMG-assisted mode: relative SD of a fascicle's force given its electrode's nEMG (seed 003
  # Eq. 3 read as the gains' negative log-likelihood, one measurement per electrode; see
  # docs/model.md). Between-day standard error of MVC-normalised trunk sEMG 4-36 %, mean 17 %
  # (Dankaerts et al. 2004, J Electromyogr Kinesiol 14:333); EMG-to-force nonlinearity and
  # crosstalk add to it. Assumption: 0.3.
  emg_gain_sd: 0.3
  # Minimum-cubed-stress mode: the stress that makes the criterion dimensionless,
  # sum (sigma_i / scale)^3, against the prior. Assumption: the maximal stress (a fascicle at
  # full activation costs 1); docs/model.md shows the sensitivity.
  cubed_stress_scale_pa: 6.0e+5
  # Optional bounds on the EMG-assisted gains [min, max] (null: none, as seed 003 Eq. 3).
  gain_bounds: null
# Recorded trials frame by frame (trunkstab frames, the lift stage; docs/frames.md).
frames:
  # Accelerations of the dynamic mode: at each frame, the derivatives of the least-squares
  # quadratic through the frames within this half-window (at least acceleration_min_points
  # frames, the nearest in time; one-sided at the trial's ends). Assumption: +-0.1 s passes a
  # lift's content (the acceleration of a 1 Hz sine -3 %, 2 Hz -11 %: docs/frames.md) and,
  # with 5 points at least, averages 5 frames of 15 Hz inverse kinematics.
  acceleration_half_window_s: 0.1
  acceleration_min_points: 5
  # Electrodes a trial does not record: their fascicles are recruited by the EMG-assisted QP
  # with no EMG term (their squared stress on equilibrium.cubed_stress_scale_pa), unless a
  # proxy is declared here, {missing electrode: recorded electrode whose nEMG it takes}, e.g.
  # {multifidus: longissimus_l1}. null: no proxies.
  electrode_proxies: null
  # Column maps for frames files (TSV/CSV, OpenSim .mot) and EMG files (.sto):
  # {field: column | {column: NAME, scale: S, offset: O} | {columns: [A, B]} | {value: V}}
  # (docs/frames.md). null: the files use the field names.
  column_map: null
  emg_column_map: null
  # Consecutive frames start from the previous frame's solution (forces, rhythm departures,
  # multipliers, the QP's active set), extrapolated in time (docs/frames.md: speed).
  warm_start: true
  # The lift stage: margins and critical q every N frames (0: none).
  stability_every: 0
stability:
  q: 70.0                         # seed 003: q = 70 for the margins
  q_stiffness: 5.0                # seed 003 Eq. 8: q = 5 for trunk stiffness
# Raw-signal processing (trunkstab ingest; seed 003 section 2.1, DESIGN.md section 5). Orders are
# scipy's N (a band-pass of order N has 2N poles); every filter runs forward and backward, which
# doubles the effective order and puts the designed cut-offs at -6 dB.
signals:
  emg:
    bandpass_hz: [30.0, 450.0]    # seed 003: 30-450 Hz
    bandpass_order: 4             # an 8th-order band-pass (seed 003: "8th order zero-lag")
    envelope_cutoff_hz: 2.5       # not in seed 003; 2-3 Hz suits static holds (DESIGN.md 5)
    envelope_order: 4             # seed 003: "fourth-order zero-lag" low-pass
    min_rate_hz: 900.0            # 2 x the 450 Hz band edge
    mvc_edge_s: 0.25              # envelope samples this close to a trial's ends are not MVC peaks
  imu:
    lowpass_hz: 3.0               # seed 003: zero-lag fourth-order Butterworth, 3 Hz
    order: 4
  hold:
    window_start_s: 1.5           # the steady part of each hold (the demo holds last 5 s)
    window_duration_s: 3.0
  quality:
    flat_rms_v: 1.0e-6            # raw rms (mean removed) below this: flat channel, an error
    clip_flag_fraction: 1.0e-3    # samples at the channel's extreme values: flagged above this
    clip_error_fraction: 2.0e-2   # ... and an error above this
    hum_band_hz: 1.0              # half-width of the 50/60 Hz line bands
    hum_flag_ratio: 0.2           # line-band share of the 20-450 Hz raw power: flagged above
    nemg_flag: 1.0                # task nEMG above this (MVC not maximal): flagged
ingest:
  # C3D data reader: numpy (the default: the project's bounded reader, every processor format,
  # about 10x faster) or ezc3d (run in a resource-limited worker process; the tests require
  # bit-identical results on the demo files, a real Vicon file and the c3d.org samples).
  c3d_reader: numpy
  label_map: null                 # TSV (source_label, channel) for a lab's own labels; null: none
  # Units of IMU inclinations whose file states none (a C3D point or analog channel without
  # units, a motion sidecar without Units): deg or rad; null: such a file is an error.
  imu_units: null
  mvc_tasks: [mvcflex, mvcext, mvclat, mvcaxial]
  mcap_raw_emg: true              # raw EMG (integer microvolts) in the MCAP, besides envelopes
  mcap_envelope_rate_hz: 10.0     # envelopes (2.5 Hz) and IMU angles (3 Hz) are logged at this rate
synth:
  seed: 20030                     # the demo cohort is a pure function of this seed
  n_female: 20
  n_male: 20
  workers: 2                      # processes for the synth stage (results do not depend on it)
# Parameter uncertainty and global sensitivity (trunkstab uncertainty; docs/uncertainty.md);
# inputs null: the packaged pipeline/data/uncertainty.yaml.
uncertainty:
  inputs: null
  seed: 20031                     # every draw is a pure function of the seed (any workers)
  draws: 64                       # cohort draws per subject-task (Latin hypercube)
  sampler: lhs                    # lhs | sobol (scrambled; draws a power of 2)
  batch_size: 32                  # analyses per Dask task
  workers: null                   # local cluster workers (null: the machine's cores)
  scheduler: null                 # an existing cluster, e.g. tcp://host:8786 (null: local)
  interval: 0.90                  # the central interval reported per output
  survive_fraction: 0.95          # a finding survives: its sign in at least this share of draws
  sensitivity:
    # reference subject-tasks (participant/task) for the global sensitivity indices
    subject_tasks: [sub-01/shoulder10, sub-21/extended10]
    sobol_n: 256                  # Saltelli base sample (power of 2): N (G + 2) analyses
    max_sobol_inputs: 8           # more inputs than this: Morris screening first
    morris_trajectories: 10       # r: r (D + 1) analyses
    morris_levels: 4
    conf_level: 0.95              # bootstrap confidence of the indices
    num_resamples: 200
