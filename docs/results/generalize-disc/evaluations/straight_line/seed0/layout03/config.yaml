scenario:
  area: [0.0, 300.0, 0.0, 300.0]
  altitude: 60.0
  start: [0.0, 0.0]
  destination: [280.0, 280.0]
  slots: 40
  slot_duration: 1.0
  max_speed: 35.0
  arrival_radius: 10.0
  iot_nodes:
  - [284.8026309731835, 120.14923920658839]
  - [294.1293718533381, 182.62887903989156]
  - [145.17429103427898, 205.11245591823743]
  - [25.836470907411258, 148.97065525633107]
  covert_user: [232.27811442573227, 237.7851258597554]
  warden: [39.77257966985728, 224.9655333540087]
  randomize_layout: false
  min_separation: 30.0
  warden_radius: 11.694990090781799
  warden_radius_max: 30.0
radio:
  antennas: 5
  array_length: 1.0
  wavelength: 0.125
  ref_gain_db: -40.0
  pathloss_exponent: {iot: 2.0, covert: 2.0, warden: 2.0}
  noise_dbm: -140.0
  eh_efficiency: 0.6
  max_power_w: 1.0
  covertness: 0.1
  steering: paper
uav_power: {P0: 79.86, Pi: 88.63, U_tip: 120.0, v0: 4.03, d0: 0.6, rho: 1.225, s: 0.05,
  A: 0.503}
reward: {w_energy: 1.0, w_rate: 1.0, w_propulsion: 1.0, w_shaping: 0.02, boundary_penalty: 2.0,
  covert_penalty: 2.0, arrival_bonus: 10.0}
action: {layer: path, null_energy_at_user: true, projection_penalty: 1.0, beam_frame: raw}
