<?xml version="1.0" encoding="utf-8"?>
<Config Version="5">
   <DigitalIn BitID="3" BoardID="0" Debounce="0.05" Name="Head" Pressed="1" Trigger="all" />
   <DigitalIn BitID="16" BoardID="0" Debounce="0.20" Name="Clutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="17" BoardID="0" Debounce="0.05" Name="Cam-" Pressed="1" Trigger="all" />
   <DigitalIn BitID="18" BoardID="0" Debounce="0.05" Name="Cam+" Pressed="1" Trigger="all" />
   <DigitalIn BitID="19" BoardID="0" Debounce="0.20" Name="Coag" Pressed="1" Trigger="all" />
   <DigitalIn BitID="20" BoardID="0" Debounce="0.20" Name="Camera" Pressed="1" Trigger="all" />
   <DigitalIn BitID="21" BoardID="0" Debounce="0.20" Name="BiCoag" Pressed="1" Trigger="all" />
</Config>
