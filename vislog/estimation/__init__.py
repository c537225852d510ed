"""The paper's planar estimators (discrete and differential) and the 8-point baseline; numpy only."""
