"""RotorTM's vehicles and payloads (arplaboratory/RotorTM, ``rotor_tm_config/config``),
the cooperative components' defaults: one table for the plant and the allocation."""
import math

#: the ``snapdragonfly`` vehicle (``uav_params/snapdragonfly.yaml``): mass (kg), inertia (kg m^2)
QUAD_MASS, QUAD_INERTIA = 0.25, (0.000601, 0.000589, 0.001076)

#: Payloads and attachments by N: (m_l, inertia, [(r_i, l_i), ...]), r_i in the payload's body frame (m).
ROTORTM = {
    # load_params/long_bar_wood_payload.yaml, attach_mechanism/cable/2_robots_long_bar_payload_0-5m.yaml
    2: (0.104, (0.004053, 0.000013225, 0.004053), [((0.0, -0.19, 0.0097), 0.5), ((0.0, 0.19, 0.0097), 0.5)]),
    # load_params/triangular_payload.yaml,
    # attach_mechanism/cable/3_robots_triangular_payload_1-2m_1m_0-8m_different_cable_length.yaml
    3: (0.278, (0.00625019392, 0.00625019392, 0.01245978846),
        [((-0.1540, -0.267, 0.01125), 1.2), ((0.3083, 0.0, 0.01125), 0.8), ((-0.1540, 0.267, 0.01125), 1.0)]),
    # load_params/fedex_box_payload.yaml, attach_mechanism/cable/4_robots_fedex_box_0_5m.yaml
    4: (0.250, (0.000601, 0.000589, 0.01076),
        [((0.3048, -0.3048, 0.2286), 0.5), ((0.3048, 0.3048, 0.2286), 0.5), ((-0.3048, 0.3048, 0.2286), 0.5),
         ((-0.3048, -0.3048, 0.2286), 0.5)]),
}


def defaults(n):
    """RotorTM's payload for ``n`` vehicles, or (no configuration of RotorTM
    for that ``n``) a 0.5 kg disc with its ``n`` attachments evenly on a
    0.3 m circle, on 1 m cables."""
    if n in ROTORTM:
        return ROTORTM[n]
    return 0.5, (0.01, 0.01, 0.02), [((0.3 * math.cos(2 * math.pi * i / n), 0.3 * math.sin(2 * math.pi * i / n),
                                       0.0), 1.0) for i in range(n)]
