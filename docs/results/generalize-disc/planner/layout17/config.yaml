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
  - [14.310162313461927, 64.76858933607386]
  - [201.28907040894026, 215.84693360815962]
  - [182.75943521026474, 49.80706421327062]
  - [69.29943849239409, 204.00821915173427]
  covert_user: [50.559251960614496, 28.264176460148672]
  warden: [217.06058680787237, 49.40310070190282]
  randomize_layout: false
  min_separation: 30.0
  warden_radius: 3.6500586184775297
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
action: {layer: solved, null_energy_at_user: true, projection_penalty: 1.0, beam_frame: raw}
