"""flexarm.sim"""
