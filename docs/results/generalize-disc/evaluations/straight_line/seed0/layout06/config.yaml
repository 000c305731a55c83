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
  - [247.95832601654214, 92.09789930253747]
  - [129.97191523680542, 143.7347463296066]
  - [153.44341754211885, 65.2505808962992]
  - [57.05673387595969, 137.2592488354795]
  covert_user: [257.19846074409986, 258.0979898451707]
  warden: [156.64687554782242, 217.4351062823169]
  randomize_layout: false
  min_separation: 30.0
  warden_radius: 11.852554151925114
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
