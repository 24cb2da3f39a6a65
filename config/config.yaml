# Default configuration: the paper protocol; what `snakemake --cores 2` runs.
system: gprv
results: results
preload: true             # short jobs fork from one preloaded process (lpvkit.preload); false: a process each
seed: 20261213
embedding:
  route: physical
  region_samples: 200000
simulation:
  train_descents: 24
  validation_descents: 4
  dt: 0.0025
  start_altitude: 5500.0
  start_offset: 2000.0
  max_duration: 2400.0
  excitation:             # trajectories of a system without guidance (the robot arm), not the GPRV's descents
    duration: 20.0
    dt: 0.01
    hold: [0.2, 2.0]
    amplitude: 1.0
    initial_fraction: 0.5
  programme:
    homing_duration: [30.0, 120.0]
    dither: 0.05
    dither_hold: [2.0, 8.0]
    hold: [5.0, 40.0]
    straight_fraction: 0.35
    turn_delta_a: [0.1, 0.5]
    spiral_probability: 0.1
    spiral_duration: [60.0, 180.0]
    spiral_delta_a: [0.4, 0.6]
    symmetric_fraction: 0.3
    symmetric_delta_s: [0.0, 0.4]
    guidance_delta_a: [0.3, 0.5]
    guard_radius: 1500.0
    guard_angle_deg: 90.0
    min_turn_deg: 10.0
    max_turn_duration: 90.0
    max_turn_rate: 0.09
    turn_rate_per_delta_a: 0.15
    rate_limit: 0.3
    final_approach_altitude: [300.0, 500.0]
    flare_altitude: [6.0, 12.0]
    flare_rate: 0.5
  wind:
    enabled: false
    ground_speed: [0.0, 8.0]
    top_speed: [0.0, 15.0]
    top_altitude: 5500.0
    veer_deg: 45.0
    log_law_height: 100.0
    roughness: 0.05
    turbulence_sigma: [1.0, 1.0, 0.5]
    turbulence_tau: [10.0, 30.0]
    turbulence_dt: 0.1
    gust_amplitude: [3.0, 8.0]
    gust_duration: [10.0, 30.0]
    gust_interval: 120.0
    max_horizontal: 18.0
    max_vertical: 2.0
dataset:
  pi_train_samples: 500000
  pi_validation_samples: 500000
sweep:
  # the paper's rows (pca, dnn), pca-ls, and the dynamics-aware reductions (docs/reduction.md)
  methods: [pca, pca-ls, dnn, pca-xdot, pca-xdot-ls, pca-xdot-trim, pca-td, pca-td-ls, pca-tdk-ls, pca-ga, pca-ls-ga, pca-xdot-ga, pca-xdot-ls-ga, pca-tdkb-ls-ga, pca-tdkbt-ls-ga, dnn-xdot, dnn-tdk]
  normalizations: [std, minmax]
  n: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  regions: [hypercube, min-volume, mvee-axes]
  conservatism_max_n: 6
  vertices: false
dnn:
  protocol: paper
  settings: {}
  max_rows: null
  device: auto
  train_together: true
  stack_jobs: null      # one per core on a local CPU run (each on one thread), one on a cluster or a GPU
evaluation:
  flight_n: [3, 5, 10]
  flight_descent: 0
  flight_duration: null
  flight_overrun: 60.0
  record_hz: 10.0
  regions_normalization: minmax
  regions_methods: [pca, dnn]
  figure_formats: [png, pdf]
control:                  # inner-loop LPV controllers of chosen cells (docs/control.md); none by default
  cells: []
  boxes: [hypercube]
  trim_altitude: 1000.0
  trim_brake: 0.25
  decay_rate: 0.02
  step: 0.6
  step_seconds: 90.0
  landing:                # guided landings of every controller from the validation starts, calm and in wind
    descents: null        # null: all validation descents
    wind: true
    guidance: {home_radius: 600.0, final_altitude: 250.0, flare_altitude: 8.0, flare_rate: 0.5, reach_margin: 0.15,
               turn_rate: 0.08}
wind_study:               # the wind study (docs/results.md "Wind"); off here, config/wind.yaml turns it on
  enabled: false
  methods: [pca, pca-ls, pca-xdot-ls, pca-xdot-ls-ga, dnn-fast, dnn-fast-xdot]   # each formulation is fitted with each
  normalizations: [minmax]
  n: [3, 5, 10]
  flight_n: [3, 5, 10]    # flown open loop in wind through every windy validation descent
  closed_loop: true       # the flown n also land under the control section's trim LQR, in wind
mlflow:
  experiment: lpvkit-gprv
  tracking_uri: null
  artifacts: null
  sweep_run: sweep
