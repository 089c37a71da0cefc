# pierpath workflow configuration. Every key is documented in config/README.md.
# Unset keys take the built-in defaults, the paper's setup (pierpath/app/settings.py, tabled in
# config/README.md); a `defaults:` block here would override them for every scenario, and a
# scenario may override any of them.

scenarios:
  grid20:
    table: 1
    title: "Static 20 × 20 grid map"
    map: config/maps/grid20.txt
    start: [1, 1]
    goal: [20, 20]

  grid30:
    table: 2
    title: "Static 30 × 30 grid map"
    map: config/maps/grid30.txt
    start: [1, 1]
    goal: [30, 30]

  pier2_downstream:
    table: 3
    title: "Tandem piers, single target downstream"
    flow: &tandem_flow
      source: builtin          # builtin | openfoam | export
      layout: tandem           # D = 2 m, Lu = 15D, L = 3D, Ld = 46D, W = 30D (Fig. 7)
      inlet_speed: 1.2         # m/s (Re = 2.39e6)
      mesh_size: 1.0           # m, away from the piers
    gridmap: &tandem_window
      window: [18, 15, 48, 45] # x0, y0, x1, y1 in m: 30 m × 30 m around the piers
      n: 30                    # 30 × 30 cells of 1 m
      m: 5                     # 5 × 5 sub-samples per cell near the piers (strongest kept)
      near: 2.0                # m from a pier wall
      inflate: 0.0             # m added to each pier radius
    vmax: 1.3
    start: [2, 15]             # before the front pier, just below the piers' axis
    goal: [29, 16]             # behind the rear pier: moving with the current

  pier2_upstream:
    table: 4
    title: "Tandem piers, single target upstream"
    flow: *tandem_flow
    gridmap: *tandem_window
    vmax: 1.3
    start: [29, 16]            # the reverse task: against the current, the straight route
    goal: [2, 15]              # runs through the fast zones beside both piers

  piers4:
    table: 5
    title: "Four piers (two tandem pairs), four targets"
    flow:
      source: builtin
      layout: four             # two tandem pairs side by side, 4D apart (Fig. 12)
      inlet_speed: 1.2
      mesh_size: 1.0
    gridmap:
      window: [18, 13, 48, 43] # the pairs at grid rows ~13 and ~21, columns ~12 and ~18
      n: 30
      m: 5
      near: 2.0
      inflate: 0.0
    vmax: 1.4
    targets: [[8, 5], [27, 12], [29, 19], [1, 26]]   # P1 (the start), P2, P3, P4

  pier3d_downstream:
    table: 6
    title: "3D tandem piers, downstream"
    flow: &flow3d
      source: builtin
      layout: tandem
      inlet_speed: 1.2
      height: 10.0             # Z = 5D (Fig. 16)
      layers: 10
      profile: inverse-c       # fastest at mid-depth, symmetric about it
      mesh_size: 1.5
    gridmap: &window3d
      window: [18, 15, 0, 48, 45, 10]   # x0, y0, z0, x1, y1, z1 in m
      n: 30
      k: 10
      m: 3
      near: 2.0
      inflate: 0.0
    vmax: 1.4
    start: [2, 15, 5]
    goal: [29, 16, 5]

  pier3d_upstream:
    table: 6
    title: "3D tandem piers, upstream"
    flow: *flow3d
    gridmap: *window3d
    vmax: 1.4
    start: [29, 16, 5]
    goal: [2, 15, 5]

# The steady CFD cross-check (`snakemake -c2 crosscheck_steady`, needs OpenFOAM): builtin solver against
# simpleFoam k-omega SST on the same mesh size, compared on each scenario's planning grid.
crosscheck:
  scenarios: [pier2_upstream, piers4]
  iterations: 2000
  average_last: 500

# The ablation (`snakemake -c2 ablation`): each `ga` switch flipped alone from the paper's
# reading, trials per scenario (results/ablation/).
ablation:
  scenarios: {grid20: 30, grid30: 30, pier2_upstream: 30, piers4: 10}

# Parameter sweeps (`snakemake -c2 sweeps`): one scenario per value, a summary per sweep.
sweeps:
  vmax_upstream:
    scenario: pier2_upstream
    parameter: vmax           # vmax | trials | flow.inlet_speed | flow.mesh_size | gridmap.n
    values: [1.25, 1.3, 1.4, 1.6, 2.0]
