# A band of frequencies [low_hz, high_hz], in hertz.
float64 low_hz
float64 high_hz
