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
description: lpvkit workflow configuration. Every key is required; unknown keys are an error.
type: object
additionalProperties: false
required: [system, results, seed, embedding, simulation, dataset, sweep, dnn, evaluation, mlflow]
properties:
  system:
    type: string
    enum: [gprv, robot-arm]
    description: the nonlinear system to embed and reduce
  results:
    type: string
    minLength: 1
    description: folder everything is written to
  seed:
    type: integer
    minimum: 0
    description: master seed; every random choice derives from it
  embedding:
    type: object
    additionalProperties: false
    required: [route, region_samples]
    properties:
      route:
        type: string
        enum: [physical, ftc]
        description: factorization route of the exact embedding
      region_samples:
        type: integer
        minimum: 1000
        description: uniform samples of the operating region for the inner bounds of Θ
  simulation:
    type: object
    description: typical guided descents (gprv-model.md §6), RK4 at 1/dt until touchdown, one shard per descent
    additionalProperties: false
    required: [train_descents, validation_descents, dt, start_altitude, start_offset, max_duration, programme, wind]
    properties:
      train_descents:
        type: integer
        minimum: 1
        description: training descents (about 5.3e5 samples each from 5.5 km at 400 Hz)
      validation_descents:
        type: integer
        minimum: 1
        description: validation descents, from their own seed stream
      dt:
        type: number
        exclusiveMinimum: 0
        maximum: 0.05
        description: RK4 step and sample period [s] (0.0025 = the paper's 400 Hz)
      start_altitude:
        type: number
        minimum: 20
        maximum: 11000
        description: altitude of parafoil opening [m]
      start_offset:
        type: number
        minimum: 0
        description: x0, y0 ~ U(±start_offset) from the landing site [m]
      max_duration:
        type: number
        exclusiveMinimum: 0
        description: a descent not landed by then is an error [s]
      programme:
        type: object
        description: brake programme of a guided descent (homing, energy management, final approach, flare)
        additionalProperties: false
        required: [homing_duration, dither, dither_hold, hold, straight_fraction, turn_delta_a, spiral_probability,
                   spiral_duration, spiral_delta_a, symmetric_fraction, symmetric_delta_s, guidance_delta_a, guard_radius,
                   guard_angle_deg, min_turn_deg, max_turn_duration, max_turn_rate, turn_rate_per_delta_a, rate_limit,
                   final_approach_altitude, flare_altitude, flare_rate]
        properties:
          homing_duration: {$ref: "#/$defs/nonnegative_range", description: "homing phase length from release [s]"}
          dither: {type: number, minimum: 0, maximum: 1, description: max brake dither while homing}
          dither_hold: {$ref: "#/$defs/positive_range", description: "time per dither level [s]"}
          hold: {$ref: "#/$defs/positive_range", description: "duration of an energy-management segment [s]"}
          straight_fraction: {type: number, minimum: 0, maximum: 1, description: share of straight segments}
          turn_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of an energy-management turn"}
          spiral_probability: {type: number, minimum: 0, maximum: 1, description: share of turning segments that are spirals}
          spiral_duration: {$ref: "#/$defs/positive_range", description: "spiral length [s]"}
          spiral_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of a spiral"}
          symmetric_fraction: {type: number, minimum: 0, maximum: 1, description: share of segments with symmetric brake}
          symmetric_delta_s: {$ref: "#/$defs/fraction_range", description: δ_s of those segments}
          guidance_delta_a: {$ref: "#/$defs/fraction_range", description: "|δ_a| of the homing, corrective and final turns"}
          guard_radius: {type: number, minimum: 0, description: "distance from the site beyond which the vehicle turns back when heading away [m]"}
          guard_angle_deg: {type: number, minimum: 0, maximum: 180, description: "heading error that counts as heading away [deg]"}
          min_turn_deg: {type: number, minimum: 0, maximum: 180, description: "heading errors below this need no guidance turn [deg]"}
          max_turn_duration: {type: number, exclusiveMinimum: 0, description: "longest guidance turn [s]"}
          max_turn_rate: {type: number, exclusiveMinimum: 0, description: "yaw-rate cap of every δ_a command [rad/s]"}
          turn_rate_per_delta_a: {type: number, exclusiveMinimum: 0, description: "yaw rate per unit δ_a at sea level [rad/s], scales with 1/sqrt(ρ)"}
          rate_limit: {type: number, exclusiveMinimum: 0, description: "brake rate limit [1/s]"}
          final_approach_altitude: {$ref: "#/$defs/nonnegative_range", description: "final approach starts below this altitude [m]"}
          flare_altitude: {$ref: "#/$defs/nonnegative_range", description: "flare starts below this altitude [m]"}
          flare_rate: {type: number, exclusiveMinimum: 0, description: "brake ramp to full in the flare [1/s]"}
      wind:
        type: object
        description: "wind model of gprv-model.md §6 (off in the paper: w = 0)"
        additionalProperties: false
        required: [enabled, ground_speed, top_speed, top_altitude, veer_deg, log_law_height, roughness, turbulence_sigma,
                   turbulence_tau, turbulence_dt, gust_amplitude, gust_duration, gust_interval, max_horizontal, max_vertical]
        properties:
          enabled: {type: boolean, description: simulate with wind (shards then carry w_x, w_y, w_z)}
          ground_speed: {$ref: "#/$defs/nonnegative_range", description: "mean wind at the bottom of the linear profile [m/s]"}
          top_speed: {$ref: "#/$defs/nonnegative_range", description: "mean wind at top_altitude [m/s]"}
          top_altitude: {type: number, exclusiveMinimum: 0, description: "top of the linear profile [m]"}
          veer_deg: {type: number, minimum: 0, maximum: 180, description: "max direction change from ground to top [deg]"}
          log_law_height: {type: number, exclusiveMinimum: 0, description: "below it the speed follows the log law [m]"}
          roughness: {type: number, exclusiveMinimum: 0, description: "log-law roughness length z0 [m]"}
          turbulence_sigma:
            type: array
            items: {type: number, minimum: 0}
            minItems: 3
            maxItems: 3
            description: "Gauss–Markov turbulence σ per inertial axis [m/s]"
          turbulence_tau: {$ref: "#/$defs/positive_range", description: "turbulence correlation time τ = L/V [s]"}
          turbulence_dt: {type: number, exclusiveMinimum: 0, description: "time grid of the turbulence samples [s]"}
          gust_amplitude: {$ref: "#/$defs/nonnegative_range", description: "1-cosine gust amplitude [m/s]"}
          gust_duration: {$ref: "#/$defs/positive_range", description: "1-cosine gust length [s]"}
          gust_interval: {type: number, exclusiveMinimum: 0, description: "mean time between gusts [s]"}
          max_horizontal: {type: number, minimum: 0, description: "clip of the horizontal wind [m/s]"}
          max_vertical: {type: number, minimum: 0, description: "clip of |w_z| [m/s]"}
  dataset:
    type: object
    description: the Π_N tables sampled from the shards
    additionalProperties: false
    required: [pi_train_samples, pi_validation_samples]
    properties:
      pi_train_samples:
        type: integer
        minimum: 1
        description: "rows of pi_train.parquet (paper: N = 5e5); at most the training samples (checked once the shards exist)"
      pi_validation_samples:
        type: integer
        minimum: 1
        description: rows of pi_validation.parquet (all validation samples if they are fewer)
  sweep:
    type: object
    description: the scheduling-reduction sweep, one cell per method × normalization × n
    additionalProperties: false
    required: [methods, normalizations, n, regions, vertices]
    properties:
      methods:
        type: array
        items: {type: string, enum: [pca, pca-ls, dnn, dnn-fast, dnn-paper-pca, dnn-paper-es, dnn-fast-pca, dnn-fast-es]}
        minItems: 1
        uniqueItems: true
        description: "reduction methods: pca (paper §3.1), pca-ls (PCA map, least-squares re-fit of M̂ on ẋ), dnn (§3.2, dnn.protocol), dnn-{preset} (a protocol preset beside it)"
      normalizations:
        type: array
        items: {type: string, enum: [std, minmax]}
        minItems: 1
        uniqueItems: true
        description: normalization of Π (paper Remark 1)
      n:
        type: array
        items: {type: integer, minimum: 1}
        minItems: 1
        uniqueItems: true
        description: "reduced scheduling dimensions n_θ̂, at most n_Π (the embedding's scheduling entries; lpvkit.config_checks)"
      regions:
        type: array
        items: {type: string, enum: [hypercube, min-volume, mvee-axes]}
        minItems: 1
        uniqueItems: true
        description: box constructions of Θ̂ exported with every cell
      vertices:
        type: boolean
        description: also export the 2^n vertex systems of every box (n ≤ 10)
  dnn:
    type: object
    description: training of the DNN cells (paper §3.2, §4.2.2)
    additionalProperties: false
    required: [protocol, settings, max_rows, device, train_together]
    properties:
      protocol:
        type: string
        enum: [paper, paper-pca, paper-es, fast, fast-pca, fast-es]
        description: "protocol preset of the plain dnn cells (paper: the paper's; the others are measured against it)"
      settings:
        type: object
        description: "overrides of protocol settings for every DNN cell, e.g. {epochs: 20} (names checked by lpvkit)"
        additionalProperties: {type: [number, string, boolean, array]}
      max_rows:
        type: [integer, "null"]
        minimum: 1
        description: "train on a seeded subsample of this many Π_train rows (null: all)"
      device:
        type: string
        pattern: "^(auto|cpu|cuda(:[0-9]+)?)$"
        description: "torch device: auto (CUDA when present), cpu, cuda, cuda:N"
      train_together:
        type: boolean
        description: "train every DNN cell in one stacked job (fast); each cell stays a target that retrains alone"
  evaluation:
    type: object
    description: error measures of every cell, open-loop flights against the nonlinear model, the paper's figures
    additionalProperties: false
    required: [flight_n, flight_descent, flight_duration, flight_overrun, record_hz, regions_normalization, regions_methods,
               figure_formats]
    properties:
      flight_n:
        type: array
        items: {type: integer, minimum: 1}
        uniqueItems: true
        description: "n_θ̂ of the cells flown open-loop for every method × normalization (paper Fig. 4: 3, 5, 10); only those in sweep.n fly"
      flight_descent:
        type: integer
        minimum: 0
        description: validation descent whose initial state and held brake inputs every flight replays
      flight_duration:
        type: [number, "null"]
        exclusiveMinimum: 0
        description: "replay only the first seconds of the descent [s] (null: the whole descent); a multiple of simulation.dt"
      flight_overrun:
        type: number
        minimum: 0
        description: "after the replayed inputs, hold the last one this long so a slower model can still land [s]; a multiple of simulation.dt"
      record_hz:
        type: number
        exclusiveMinimum: 0
        description: "sample rate of the stored flight trajectories [Hz] (metrics use every RK4 step); 1/(record_hz·simulation.dt) must be a whole number"
      regions_normalization:
        type: string
        enum: [std, minmax]
        description: normalization of the n_θ̂ = 3 cells drawn in Fig. 5
      regions_methods:
        type: array
        items: {type: string, enum: [pca, pca-ls, dnn, dnn-fast, dnn-paper-pca, dnn-paper-es, dnn-fast-pca, dnn-fast-es]}
        uniqueItems: true
        description: "methods drawn in Fig. 5 (those in sweep.methods), one panel each"
      figure_formats:
        type: array
        items: {type: string, enum: [png, pdf, svg]}
        minItems: 1
        uniqueItems: true
        description: file formats of every figure
  mlflow:
    type: object
    description: "MLflow tracking of the sweep (docs/tracking.md): one experiment, a parent run, one run per cell"
    additionalProperties: false
    required: [experiment, tracking_uri, artifacts, sweep_run]
    properties:
      experiment:
        type: string
        minLength: 1
        pattern: "^[^'\\\\]+$"
        description: experiment name (created by rule mlflow_init; every cell run goes there)
      tracking_uri:
        type: [string, "null"]
        minLength: 1
        description: "tracking store, e.g. http://host:5000 (null: sqlite:///<results>/mlflow.db); env MLFLOW_TRACKING_URI wins"
      artifacts:
        type: [string, "null"]
        minLength: 1
        description: "artifact folder (relative to results) or URI (null: <results>/mlartifacts, or a tracking server's own root)"
      sweep_run:
        type: string
        minLength: 1
        pattern: "^[^'\\\\]+$"
        description: name of the parent run the cell runs belong to (a new name starts a new set of cell runs)
