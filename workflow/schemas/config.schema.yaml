$schema: "https://json-schema.org/draft/2020-12/schema"
$defs:
  range:
    description: "[low, high], drawn uniformly per descent"
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
  fraction_range:
    description: "[low, high] within [0, 1]"
    type: array
    items: {type: number, minimum: 0, maximum: 1}
    minItems: 2
    maxItems: 2
  positive_range:
    description: "[low, high] of positive numbers"
    type: array
    items: {type: number, exclusiveMinimum: 0}
    minItems: 2
    maxItems: 2
  nonnegative_range:
    description: "[low, high] of numbers >= 0"
    type: array
    items: {type: number, minimum: 0}
    minItems: 2
    maxItems: 2
description: >-
  lpvkit workflow configuration. Every key has a default, the paper protocol of config/config.yaml (a test
  keeps the two equal), so an overlay (config/quick.yaml, config/smoke.yaml) holds only what differs;
  unknown keys are an error.
type: object
additionalProperties: false
properties:
  system:
    type: string
    enum: [gprv, robot_arm]
    description: the nonlinear system to embed and reduce
    default: "gprv"
  results:
    type: string
    minLength: 1
    description: "folder everything is written to, the local MLflow store too (<results>/mlflow.db); one per config: results/quick, results/smoke, ..."
    default: "results"
  preload:
    type: boolean
    description: >-
      run the short jobs on a preload server that has imported lpvkit's stack once (lpvkit.preload; local runs
      only); false runs every job in a process of its own
    default: true
  seed:
    type: integer
    minimum: 0
    description: master seed; every random choice derives from it
    default: 20261213
  embedding:
    type: object
    default: {}
    additionalProperties: false
    properties:
      route:
        type: string
        enum: [physical, ftc, gravity-attitude]
        description: "factorization route of the exact embedding: physical (the paper's), ftc, or gravity-attitude (GPRV only: gravity through the attitude, not r)"
        default: "physical"
      region_samples:
        type: integer
        minimum: 1000
        description: uniform samples of the operating region for the inner bounds of Θ
        default: 200000
  simulation:
    type: object
    default: {}
    description: typical guided descents (gprv-model.md §6), RK4 at 1/dt until touchdown, one shard per descent
    additionalProperties: false
    properties:
      train_descents:
        type: integer
        minimum: 1
        description: training descents (about 5.3e5 samples each from 5.5 km at 400 Hz)
        default: 24
      validation_descents:
        type: integer
        minimum: 1
        description: validation descents, from their own seed stream
        default: 4
      dt:
        type: number
        exclusiveMinimum: 0
        maximum: 0.05
        description: RK4 step and sample period [s] (0.0025 = the paper's 400 Hz)
        default: 0.0025
      start_altitude:
        type: number
        minimum: 20
        maximum: 11000
        description: altitude of parafoil opening [m]
        default: 5500.0
      start_offset:
        type: number
        minimum: 0
        description: x0, y0 ~ U(±start_offset) from the landing site [m]
        default: 2000.0
      max_duration:
        type: number
        exclusiveMinimum: 0
        description: a descent not landed by then is an error [s]
        default: 2400.0
      excitation:
        type: object
        default: {}
        description: "excitation trajectories of a system without guidance (the arm: trajectories 'excitation'): random-step inputs; train_descents/validation_descents count them"
        additionalProperties: false
        properties:
          duration: {type: number, exclusiveMinimum: 0, description: "length of a trajectory [s]", default: 20.0}
          dt: {type: number, exclusiveMinimum: 0, description: "RK4 step and sample period [s]", default: 0.01}
          hold: {$ref: "#/$defs/positive_range", description: "time each input level is held [s]", default: [0.2, 2.0]}
          amplitude: {type: number, exclusiveMinimum: 0, maximum: 1, description: "input levels within this fraction of the input bounds", default: 1.0}
          initial_fraction: {type: number, minimum: 0, maximum: 1, description: "initial state within this fraction of the operating region", default: 0.5}
      programme:
        type: object
        default: {}
        description: brake programme of a guided descent (homing, energy management, final approach, flare)
        additionalProperties: false
        properties:
          homing_duration: {$ref: "#/$defs/nonnegative_range", description: "homing phase length from release [s]", default: [30.0, 120.0]}
          dither: {type: number, minimum: 0, maximum: 1, description: max brake dither while homing, default: 0.05}
          dither_hold: {$ref: "#/$defs/positive_range", description: "time per dither level [s]", default: [2.0, 8.0]}
          hold: {$ref: "#/$defs/positive_range", description: "duration of an energy-management segment [s]", default: [5.0, 40.0]}
          straight_fraction: {type: number, minimum: 0, maximum: 1, description: share of straight segments, default: 0.35}
          turn_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of an energy-management turn", default: [0.1, 0.5]}
          spiral_probability: {type: number, minimum: 0, maximum: 1, description: share of turning segments that are spirals, default: 0.1}
          spiral_duration: {$ref: "#/$defs/positive_range", description: "spiral length [s]", default: [60.0, 180.0]}
          spiral_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of a spiral", default: [0.4, 0.6]}
          symmetric_fraction: {type: number, minimum: 0, maximum: 1, description: share of segments with symmetric brake, default: 0.3}
          symmetric_delta_s: {$ref: "#/$defs/fraction_range", description: δ_s of those segments, default: [0.0, 0.4]}
          guidance_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of the homing, corrective and final turns", default: [0.3, 0.5]}
          guard_radius: {type: number, minimum: 0, description: "distance from the site beyond which the vehicle turns back when heading away [m]", default: 1500.0}
          guard_angle_deg: {type: number, minimum: 0, maximum: 180, description: "heading error that counts as heading away [deg]", default: 90.0}
          min_turn_deg: {type: number, minimum: 0, maximum: 180, description: "heading errors below this need no guidance turn [deg]", default: 10.0}
          max_turn_duration: {type: number, exclusiveMinimum: 0, description: "longest guidance turn [s]", default: 90.0}
          max_turn_rate: {type: number, exclusiveMinimum: 0, description: "yaw-rate cap of every δ_a command [rad/s]", default: 0.09}
          turn_rate_per_delta_a: {type: number, exclusiveMinimum: 0, description: "yaw rate per unit δ_a at sea level [rad/s], scales with 1/sqrt(ρ)", default: 0.15}
          rate_limit: {type: number, exclusiveMinimum: 0, description: "brake rate limit [1/s]", default: 0.3}
          final_approach_altitude: {$ref: "#/$defs/nonnegative_range", description: "final approach starts below this altitude [m]", default: [300.0, 500.0]}
          flare_altitude: {$ref: "#/$defs/nonnegative_range", description: "flare starts below this altitude [m]", default: [6.0, 12.0]}
          flare_rate: {type: number, exclusiveMinimum: 0, description: "brake ramp to full in the flare [1/s]", default: 0.5}
      wind:
        type: object
        default: {}
        description: "wind model of gprv-model.md §6 (off in the paper: w = 0)"
        additionalProperties: false
        properties:
          enabled: {type: boolean, description: simulate with wind (shards then carry w_x, w_y, w_z), default: false}
          ground_speed: {$ref: "#/$defs/nonnegative_range", description: "mean wind at the bottom of the linear profile [m/s]", default: [0.0, 8.0]}
          top_speed: {$ref: "#/$defs/nonnegative_range", description: "mean wind at top_altitude [m/s]", default: [0.0, 15.0]}
          top_altitude: {type: number, exclusiveMinimum: 0, description: "top of the linear profile [m]", default: 5500.0}
          veer_deg: {type: number, minimum: 0, maximum: 180, description: "max direction change from ground to top [deg]", default: 45.0}
          log_law_height: {type: number, exclusiveMinimum: 0, description: "below it the speed follows the log law [m]", default: 100.0}
          roughness: {type: number, exclusiveMinimum: 0, description: "log-law roughness length z0 [m]", default: 0.05}
          turbulence_sigma:
            type: array
            items: {type: number, minimum: 0}
            minItems: 3
            maxItems: 3
            description: "Gauss–Markov turbulence σ per inertial axis [m/s]"
            default: [1.0, 1.0, 0.5]
          turbulence_tau: {$ref: "#/$defs/positive_range", description: "turbulence correlation time τ = L/V [s]", default: [10.0, 30.0]}
          turbulence_dt: {type: number, exclusiveMinimum: 0, description: "time grid of the turbulence samples [s]", default: 0.1}
          gust_amplitude: {$ref: "#/$defs/nonnegative_range", description: "1-cosine gust amplitude [m/s]", default: [3.0, 8.0]}
          gust_duration: {$ref: "#/$defs/positive_range", description: "1-cosine gust length [s]", default: [10.0, 30.0]}
          gust_interval: {type: number, exclusiveMinimum: 0, description: "mean time between gusts [s]", default: 120.0}
          max_horizontal: {type: number, minimum: 0, description: "clip of the horizontal wind [m/s]", default: 18.0}
          max_vertical: {type: number, minimum: 0, description: "clip of |w_z| [m/s]", default: 2.0}
  dataset:
    type: object
    default: {}
    description: the Π_N tables sampled from the shards
    additionalProperties: false
    properties:
      pi_train_samples:
        type: integer
        minimum: 1
        description: "rows of pi_train.parquet (paper: N = 5e5); at most the training samples (checked once the shards exist)"
        default: 500000
      pi_validation_samples:
        type: integer
        minimum: 1
        description: rows of pi_validation.parquet (all validation samples if they are fewer)
        default: 500000
  sweep:
    type: object
    default: {}
    description: the scheduling-reduction sweep, one cell per method × normalization × n
    additionalProperties: false
    properties:
      methods:
        type: array
        items: {type: string}
        minItems: 1
        uniqueItems: true
        description: "reduction methods: pca (paper §3.1), pca-ls (PCA map, least-squares re-fit of M̂ on ẋ), the dynamics-aware pca-xdot (ẋ-weighted PCA), pca-xdot-ls (its map, M̂ re-fitted on ẋ), pca-xdot-trim (ẋ-weighted, centred at the trim), pca-td (touchdown-weighted: each entry by how far its error moves the touchdown point; descent systems), pca-td-ls (its map, M̂ re-fitted on ẋ), pca-tdk-ls (pca-td-ls with the position rows weighted more: its own map), the same on the gravity-attitude route (*-ga), pca-tdkb-ls-ga (pca-tdk-ls's weights, each component confined to the kinematic or the dynamic rows: block PCA, on the gravity-attitude route), pca-tdkbt-ls-ga (its map, M̂ re-fitted on ẋ with the system's steady glides and turns weighted in: the trim-held re-fit), dnn (§3.2, dnn.protocol), dnn-{preset} (a protocol preset beside it, e.g. dnn-xdot: the ẋ loss, dnn-tdk: the ẋ loss in metres of touchdown); names checked against lpvkit.cells.methods(); docs/reduction.md"
        default: ["pca", "pca-ls", "dnn", "pca-xdot", "pca-xdot-ls", "pca-xdot-trim", "pca-td", "pca-td-ls", "pca-tdk-ls", "pca-ga", "pca-ls-ga", "pca-xdot-ga", "pca-xdot-ls-ga", "pca-tdkb-ls-ga", "pca-tdkbt-ls-ga", "dnn-xdot", "dnn-tdk"]
      normalizations:
        type: array
        items: {type: string}
        minItems: 1
        uniqueItems: true
        description: "normalization of Π (paper Remark 1): std, minmax, none (raw entries, centred; lpvkit.reduction.NORMALIZATION_KINDS)"
        default: ["std", "minmax"]
      n:
        type: array
        items: {type: integer, minimum: 1}
        minItems: 1
        uniqueItems: true
        description: "reduced scheduling dimensions n_θ̂, at most n_Π (the embedding's scheduling entries; lpvkit.config_checks)"
        default: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
      regions:
        type: array
        items: {type: string}
        minItems: 1
        uniqueItems: true
        description: "box constructions of Θ̂ exported with every cell: hypercube, min-volume, mvee-axes (lpvkit.regions.METHODS)"
        default: ["hypercube", "min-volume", "mvee-axes"]
      conservatism_max_n:
        type: integer
        minimum: 0
        maximum: 6
        description: "largest n_θ̂ whose conservatism (box volume over the θ̂ cloud's convex-hull volume) is computed; Qhull takes seconds up to n = 5 and minutes per cell at n = 6, and is intractable above"
        default: 6
      vertices:
        type: boolean
        description: also export the 2^n vertex systems of every box (n ≤ 10)
        default: false
  dnn:
    type: object
    default: {}
    description: training of the DNN cells (paper §3.2, §4.2.2)
    additionalProperties: false
    properties:
      protocol:
        type: string
        description: "protocol preset of the plain dnn cells (paper: the paper's; the others, lpvkit.reduction.dnn.protocol.PROTOCOLS, are measured against it)"
        default: "paper"
      settings:
        type: object
        description: "overrides of protocol settings for every DNN cell, e.g. {epochs: 20} (names checked by lpvkit)"
        additionalProperties: {type: [number, string, boolean, array]}
        default: {}
      max_rows:
        type: [integer, "null"]
        minimum: 1
        description: "train on a seeded subsample of this many Π_train rows (null: all)"
        default: null
      device:
        type: string
        pattern: "^(auto|cpu|cuda(:[0-9]+)?)$"
        description: "torch device: auto (CUDA when present), cpu, cuda, cuda:N"
        default: "auto"
      train_together:
        type: boolean
        description: "train every DNN cell in one stacked job (fast); each cell stays a target that retrains alone"
        default: true
      stack_jobs:
        type: [integer, "null"]
        minimum: 1
        description: "split the stack into this many jobs (each protocol's cells dealt round-robin), each on its share of the DNN threads (null: one per core, one thread each, on a local CPU run; one job on a cluster or with device cuda); another split changes a cell's numbers at float32 round-off only; the default gives those of one job on every core (one sub-stack per thread)"
        default: null
  evaluation:
    type: object
    default: {}
    description: error measures of every cell, open-loop flights against the nonlinear model, the paper's figures
    additionalProperties: false
    properties:
      flight_n:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        description: "n_θ̂ of the cells flown open-loop for every method × normalization (paper Fig. 4: 3, 5, 10); only those in sweep.n fly"
        default: [3, 5, 10]
      flight_descent:
        type: integer
        minimum: 0
        description: validation descent whose initial state and held brake inputs every flight replays
        default: 0
      flight_duration:
        type: [number, "null"]
        exclusiveMinimum: 0
        description: "replay only the first seconds of the descent [s] (null: the whole descent); a multiple of simulation.dt"
        default: null
      flight_overrun:
        type: number
        minimum: 0
        description: "after the replayed inputs, hold the last one this long so a slower model can still land [s]; a multiple of simulation.dt"
        default: 60.0
      record_hz:
        type: number
        exclusiveMinimum: 0
        description: "sample rate of the stored flight trajectories [Hz] (metrics use every RK4 step); 1/(record_hz·simulation.dt) must be a whole number"
        default: 10.0
      regions_normalization:
        type: string
        description: normalization of the n_θ̂ = 3 cells drawn in Fig. 5
        default: "minmax"
      regions_methods:
        type: array
        items: {type: string}
        uniqueItems: true
        description: "methods drawn in Fig. 5 (those in sweep.methods), one panel each"
        default: ["pca", "dnn"]
      figure_formats:
        type: array
        items: {type: string, enum: [png, pdf, svg]}
        minItems: 1
        uniqueItems: true
        description: file formats of every figure
        default: ["png", "pdf"]
  control:
    type: object
    default: {}
    description: "inner-loop LPV controllers (docs/control.md): LMI state feedback over each box of the chosen cells, checked in NumPy, flown on the nonlinear model"
    additionalProperties: false
    properties:
      cells:
        type: array
        items: {type: string, pattern: "^[a-z0-9-]+/[a-z]+/n[0-9]+$"}
        uniqueItems: true
        description: "cells (method/normalization/nN, each in the sweep) whose controller is synthesized; empty: none"
        default: []
      boxes:
        type: array
        items: {type: string}
        minItems: 1
        uniqueItems: true
        description: "boxes (of sweep.regions) each controller is synthesized over"
        default: ["hypercube"]
      trim_altitude:
        type: number
        exclusiveMinimum: 0
        description: "altitude of the braked trim the controller works about [m]"
        default: 1000.0
      trim_brake:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        description: "symmetric brake of that trim [1]: leaves authority both ways"
        default: 0.25
      decay_rate:
        type: number
        minimum: 0
        description: "decay rate every gain guarantees over its box [1/s]"
        default: 0.02
      step:
        type: number
        description: "heading step the nonlinear check flies [rad]"
        default: 0.6
      step_seconds:
        type: number
        exclusiveMinimum: 0
        description: "duration of that check [s]"
        default: 90.0
      landing:
        type: object
        default: {}
        description: "guided closed-loop landings of every controller from the validation descents' starts (docs/control.md)"
        additionalProperties: false
        properties:
          descents:
            type: [integer, "null"]
            minimum: 1
            description: "validation starts to land from; null: all of simulation.validation_descents"
            default: null
          wind:
            type: boolean
            description: "also land in the §6 wind (simulation.wind's model, switched on), besides calm air"
            default: true
          guidance:
            type: object
            default: {}
            description: "the landing guidance (lpvkit.control.guidance.GuidanceConfig)"
            additionalProperties: false
            properties:
              home_radius: {type: number, exclusiveMinimum: 0, default: 600.0, description: "homing ends this close to the final-approach point [m]"}
              final_altitude: {type: number, exclusiveMinimum: 0, default: 250.0, description: "the final approach starts at this altitude at the latest [m]"}
              flare_altitude: {type: number, minimum: 0, default: 8.0, description: "the flare starts at this altitude [m]"}
              flare_rate: {type: number, exclusiveMinimum: 0, default: 0.5, description: "both brakes ramp to 1 at this rate in the flare [1/s]"}
              reach_margin: {type: number, minimum: 0, default: 0.15, description: "energy management ends once the height left is within this fraction above a glide to the target [1]"}
              turn_rate: {type: number, exclusiveMinimum: 0, default: 0.08, description: "the turn rate that reach check plans with [rad/s]"}
  wind_study:
    type: object
    default: {}
    description: "the wind study (docs/results.md, 'Wind'): windy descents beside the calm ones, three formulations of the reduced model measured and flown in wind; off by default (config/wind.yaml turns it on)"
    additionalProperties: false
    properties:
      enabled: {type: boolean, default: false, description: "simulate the windy descents (simulation.wind with enabled true, the same seeds) and run the study"}
      methods:
        type: array
        items: {type: string}
        minItems: 1
        uniqueItems: true
        description: "methods of the sweep each formulation is fitted with: PCA family (lpvkit.reduction.pca_methods) or DNN (dnn, dnn-{preset}; trained at every n in one stack with the dnn: settings)"
        default: ["pca", "pca-ls", "pca-xdot-ls", "pca-xdot-ls-ga", "dnn-fast", "dnn-fast-xdot"]
      normalizations:
        type: array
        items: {type: string, enum: ["std", "minmax", "none"]}
        minItems: 1
        uniqueItems: true
        description: "normalizations of Π each formulation is fitted with"
        default: ["minmax"]
      n:
        type: array
        items: {type: integer, minimum: 1}
        minItems: 1
        uniqueItems: true
        description: "n_θ̂ of the study's rows"
        default: [3, 5, 10]
      flight_n:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        description: "n_θ̂ (of wind_study.n) also flown open loop in wind on every windy validation descent"
        default: [3, 5, 10]
      closed_loop:
        type: boolean
        default: true
        description: "also land the flown n_θ̂ (and the nonlinear GPRV, and exact-w0) under one fixed controller, the control section's trim LQR with its landing guidance, from every windy validation start in its wind: the deviation from the nonlinear closed loop measures each model with the controller held fixed"
  mlflow:
    type: object
    default: {}
    description: "MLflow tracking of the sweep (docs/tracking.md): one experiment, a parent run, one run per cell"
    additionalProperties: false
    properties:
      experiment:
        type: string
        minLength: 1
        pattern: "^[^'\\\\]+$"
        description: experiment name (created by rule mlflow_init; every cell run goes there)
        default: "lpvkit-gprv"
      tracking_uri:
        type: [string, "null"]
        minLength: 1
        description: "tracking store, e.g. http://host:5000 (null: sqlite:///<results>/mlflow.db); env MLFLOW_TRACKING_URI wins"
        default: null
      artifacts:
        type: [string, "null"]
        minLength: 1
        description: "artifact folder (relative to results) or URI (null: <results>/mlartifacts, or a tracking server's own root)"
        default: null
      sweep_run:
        type: string
        minLength: 1
        pattern: "^[^'\\\\]+$"
        description: name of the parent run the cell runs belong to (a new name starts a new set of cell runs)
        default: "sweep"
