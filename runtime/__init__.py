"""flexarm.runtime"""
