$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  pierpath workflow configuration: types and bounds (config/README.md documents every key;
  the defaults are pierpath/app/settings.py's, the GA bounds planning.algorithms.GAParams')
type: object
additionalProperties: false
required: [scenarios]
$defs:
  cell:
    type: array
    items: {type: integer, minimum: 1}
    minItems: 2
    maxItems: 3
  ga:
    type: object
    additionalProperties: false
    properties:
      population: {type: integer, minimum: 2}
      iterations: {type: integer, minimum: 0}
      pc: {type: number, minimum: 0, maximum: 1}
      pm: {type: number, minimum: 0, maximum: 1}
      crossover_attempts: {type: integer, minimum: 1}
      bridge_attempts: {type: integer, minimum: 1}
      migration_I: {type: number, minimum: 0, maximum: 1}
      migration_E: {type: number, minimum: 0, maximum: 1}
      elite_fraction: {type: number, minimum: 0, maximum: 1}
      flow_penalty: {type: number, minimum: 0}
      exact_repairs: {type: integer, minimum: 0}
      adaptive_mutation: {type: boolean}
      elite_emigrates: {type: boolean}
      baseline_loop_removal: {type: boolean}
      shared_initialization: {type: boolean}
      init_fallback: {type: boolean}
      convergence_measure: {enum: [length, cost]}
  weights:
    type: object
    additionalProperties: false
    properties:
      length: {type: number, exclusiveMinimum: 0}
      smoothness: {type: number, minimum: 0}
  defaults:
    type: object
    additionalProperties: false
    properties:
      trials: {type: integer, minimum: 1, maximum: 10000}
      ga: {$ref: "#/$defs/ga"}
      weights: {$ref: "#/$defs/weights"}
      threshold_deg: {type: number, exclusiveMinimum: 0, maximum: 180}
      clearance: {enum: [no-squeeze, corner-cut, no-corner-cut]}
      rule: {enum: [paper, physics]}
  pier:
    type: array
    items: {type: number}
    minItems: 3
    maxItems: 3
  wake:
    type: object
    additionalProperties: false
    properties:
      cd: {type: number, exclusiveMinimum: 0}
      k_width: {type: number, exclusiveMinimum: 0}
      x_origin: {type: number, minimum: 0}
      max_deficit: {type: number, exclusiveMinimum: 0, maximum: 1}
      near_factor: {type: number, exclusiveMinimum: 0}
      near_length: {type: number, exclusiveMinimum: 0}
      shelter: {type: boolean}
      shelter_power: {type: number, minimum: 0, maximum: 4}
      conserve_mass: {type: boolean}
      follow_flow: {type: boolean}
      ambient_nu: {type: number, minimum: 0}
      bubble: {type: number, minimum: 0, maximum: 1.5}
      bubble_length: {type: number, exclusiveMinimum: 0}
      bubble_width: {type: number, exclusiveMinimum: 0}
      bubble_edge: {type: number, exclusiveMinimum: 0}
  flow:
    type: object
    additionalProperties: false
    required: [source]
    properties:
      source: {enum: [builtin, openfoam, export]}
      layout: {enum: [single, tandem, four, custom]}
      diameter: {type: number, exclusiveMinimum: 0, maximum: 10000}
      inlet_speed: {type: number, exclusiveMinimum: 0, maximum: 100}
      height: {type: number, exclusiveMinimum: 0, maximum: 10000000}
      layers: {type: integer, minimum: 1, maximum: 10000}
      profile: {enum: [uniform, inverse-c]}
      domain:
        type: array
        items: {type: number, exclusiveMinimum: 0, maximum: 10000000}
        minItems: 2
        maxItems: 3
      piers: {type: array, items: {$ref: "#/$defs/pier"}, minItems: 1}
      mesh_size: {type: number, exclusiveMinimum: 0, maximum: 10000000}
      near_size: {type: number, exclusiveMinimum: 0, maximum: 10000000}
      near_radius: {type: number, exclusiveMinimum: 0, maximum: 10000000}
      wake: {anyOf: [{$ref: "#/$defs/wake"}, {type: "null"}]}
      path: {type: string}
      time: {type: number, minimum: 0, maximum: 1.0e+300}
      format: {enum: [auto, fluent, cfdpost, paraview, vtk, openfoam]}
      turbulence: {enum: [kOmegaSST, kOmega]}
      iterations: {type: integer, minimum: 1, maximum: 10000000}
      average_last: {type: integer, minimum: 0}
      threads: {type: integer, minimum: 1, maximum: 1024}
  gridmap:
    type: object
    additionalProperties: false
    required: [window, n]
    properties:
      window:
        type: array
        items: {type: number, minimum: -10000000, maximum: 10000000}
        minItems: 4
        maxItems: 6
      n: {type: integer, minimum: 1, maximum: 1000}
      m: {type: integer, minimum: 1}
      k: {type: integer, minimum: 1}
      inflate: {type: number, minimum: 0}
      near: {type: number, minimum: 0}
properties:
  defaults: {$ref: "#/$defs/defaults"}
  crosscheck:
    type: object
    additionalProperties: false
    properties:
      scenarios: {type: array, items: {type: string}, minItems: 1}
      iterations: {type: integer, minimum: 1}
      average_last: {type: integer, minimum: 0}
  ablation:
    type: object
    additionalProperties: false
    properties:
      scenarios:
        type: object
        minProperties: 1
        additionalProperties: {type: integer, minimum: 1, maximum: 10000}
  sweeps:
    type: object
    propertyNames: {pattern: "^[A-Za-z][A-Za-z0-9_-]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [scenario, parameter, values]
      properties:
        scenario: {type: string}
        parameter: {enum: [vmax, trials, flow.inlet_speed, flow.mesh_size, gridmap.n]}
        values: {type: array, items: {type: number}, minItems: 1}
  scenarios:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z][A-Za-z0-9_-]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        table: {type: integer, minimum: 1}
        title: {type: string}
        seed_from: {type: string}
        map: {type: string}
        flow: {$ref: "#/$defs/flow"}
        gridmap: {$ref: "#/$defs/gridmap"}
        vmax: {type: number, exclusiveMinimum: 0, maximum: 100}
        start: {$ref: "#/$defs/cell"}
        goal: {$ref: "#/$defs/cell"}
        targets: {type: array, items: {$ref: "#/$defs/cell"}, minItems: 2}
        algorithms: {type: array, items: {type: string}, minItems: 1}
        trials: {type: integer, minimum: 1, maximum: 10000}
        ga: {$ref: "#/$defs/ga"}
        weights: {$ref: "#/$defs/weights"}
        threshold_deg: {type: number, exclusiveMinimum: 0, maximum: 180}
        clearance: {enum: [no-squeeze, corner-cut, no-corner-cut]}
        rule: {enum: [paper, physics]}
