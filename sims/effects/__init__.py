"""What acts between the controller and the plant: the roll-moment disturbance (Fig. 18), the realism
effects (control delay, sensor noise, model mismatch), wind and gusts, and their randomisation for training."""
