"""Mitsuba plugins of mi_pcb, one per module; registered by ``mi_pcb.registry``."""
