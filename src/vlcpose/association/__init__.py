"""Association: which image point is which known point. The transmitter among a luminaire's
vertices (`transmitter`), their order and direction (`order`), a ceiling's luminaires tracked
across windows and named (`panels`), tone beacons from their tones (`beacons`)."""
