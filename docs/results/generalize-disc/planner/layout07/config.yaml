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
  - [246.45545291563204, 60.75764945655175]
  - [158.00171962539542, 218.0586317455125]
  - [122.37342402470817, 163.9732783597242]
  - [199.84502866281585, 284.2256605316207]
  covert_user: [87.41288759895308, 176.18236538259228]
  warden: [271.46304488854736, 43.62711311005043]
  randomize_layout: false
  min_separation: 30.0
  warden_radius: 10.226044231324716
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
