<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Protégé XML catalog: resolves the SDT module imports to the local Turtle files (offline). -->
<catalog prefer="public" xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog">
    <uri id="sdt" name="https://w3id.org/sdt-planner/ontology" uri="sdt.ttl"/>
    <uri id="sdt-abox" name="https://w3id.org/sdt-planner/ontology/abox" uri="sdt-abox.ttl"/>
    <uri id="sdt-actions" name="https://w3id.org/sdt-planner/ontology/actions" uri="sdt-actions.ttl"/>
    <uri id="sdt-core" name="https://w3id.org/sdt-planner/ontology/core" uri="sdt-core.ttl"/>
    <uri id="sdt-objects" name="https://w3id.org/sdt-planner/ontology/objects" uri="sdt-objects.ttl"/>
    <uri id="sdt-receptacles" name="https://w3id.org/sdt-planner/ontology/receptacles" uri="sdt-receptacles.ttl"/>
    <uri id="sdt-rules" name="https://w3id.org/sdt-planner/ontology/rules" uri="sdt-rules.ttl"/>
    <uri id="sdt-states" name="https://w3id.org/sdt-planner/ontology/states" uri="sdt-states.ttl"/>
</catalog>
