"""flexarm.generated"""
