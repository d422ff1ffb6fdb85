using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Turns its object about the world up axis through its position at a constant speed:
    /// <c>rotation = AngleAxis(yaw(t), up) * baseRotation</c>, <c>yaw(t) = startYawDeg +
    /// speedDegPerSecond * (t - start)</c>, Unity's sense of rotation. This is the pose model of
    /// meshgaze's scene file (docs/formats.md), so the recorded yaw reproduces the model exactly.
    /// </summary>
    [DisallowMultipleComponent]
    [AddComponentMenu("Meshgaze/Meshgaze Turntable")]
    public sealed class MeshgazeTurntable : MonoBehaviour
    {
        [Tooltip("Degrees per second about world up, Unity's sense (the paper's protocol: 15).")]
        public float speedDegPerSecond = 15f;
        [Tooltip("Yaw at the start of each trial, degrees.")]
        public float startYawDeg = 0f;

        Quaternion baseRotation = Quaternion.identity;
        bool hasBase;
        double startTime;
        double stoppedYawDeg;
        bool hasStopped;
        bool running;

        /// <summary>The orientation at zero yaw: the rotation the object had when it woke.</summary>
        public Quaternion BaseRotation
        {
            get
            {
                if (!hasBase) CaptureBase();
                return baseRotation;
            }
        }

        /// <summary>Whether <see cref="Restart"/> has started the turntable.</summary>
        public bool Running { get { return running; } }

        void Awake()
        {
            CaptureBase();
        }

        void CaptureBase()
        {
            baseRotation = transform.rotation;
            hasBase = true;
        }

        /// <summary>Starts turning from <see cref="startYawDeg"/> at <paramref name="now"/>.</summary>
        public void Restart(double now)
        {
            if (!hasBase) CaptureBase();
            startTime = now;
            running = true;
            hasStopped = false;
            Apply(now);
        }

        /// <summary>Stops turning at <paramref name="now"/>; the object keeps that pose.</summary>
        public void Stop(double now)
        {
            stoppedYawDeg = YawAt(now);
            hasStopped = true;
            running = false;
            Apply(now);
        }

        /// <summary>The yaw in degrees at <paramref name="time"/> (recorder clock).</summary>
        public double YawAt(double time)
        {
            if (!running) return hasStopped ? stoppedYawDeg : startYawDeg;
            return startYawDeg + speedDegPerSecond * (time - startTime);
        }

        /// <summary>Poses the object for <paramref name="time"/>.</summary>
        public void Apply(double time)
        {
            float yaw = (float)(YawAt(time) % 360.0);
            transform.rotation = Quaternion.AngleAxis(yaw, Vector3.up) * BaseRotation;
        }

        void Update()
        {
            if (running) Apply(Time.unscaledTimeAsDouble);
        }
    }
}
